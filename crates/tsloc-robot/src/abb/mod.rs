//! ABB robot controllers (feature `abb`): the EGM messages so far.

pub mod egm;
