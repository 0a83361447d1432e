//! Every async shell in one place (feature `async`), each beside its blocking twin in its
//! protocol's module: the line link ([`LineLink`]), GSI Online ([`GsiOnline`]) and Sokkia SET
//! ([`SokkiaSet`]); the GeoCOM one is [`crate::geocom::asynch::GeoCom`].

pub use crate::described::asynch::Described;
pub use crate::gsi::asynch::GsiOnline;
pub use crate::link::asynch::LineLink;
pub use crate::sokkia::asynch::SokkiaSet;
