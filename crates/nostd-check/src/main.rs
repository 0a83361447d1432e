//! A `#![no_std]` binary that links every no_std crate of tsloc. If std enters their
//! dependency graph, checking this crate fails with E0152 (duplicate `panic_impl` lang item).
#![no_std]
#![no_main]

extern crate tsloc_solver as _;
extern crate tsloc_time as _;
extern crate tsloc_station as _;
extern crate tsloc_robot as _;

/// The heap the `alloc` users (tsloc-robot's ABB codecs) link against.
#[global_allocator]
static HEAP: linked_list_allocator::LockedHeap = linked_list_allocator::LockedHeap::empty();

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {}
}
