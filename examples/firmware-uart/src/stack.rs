//! The stack's high-water mark: the RAM between the end of the statics and the stack pointer
//! is painted with a pattern at boot, and the lowest word no longer holding it marks the
//! deepest the stack went — every task's frames, the executor's and the interrupt handlers'
//! (they all run on the one main stack; the tasks' futures are statics, counted in RAM).

/// The pattern.
const PAINT: u32 = 0xA5C3_5A3C;
/// Words left unpainted just below the stack pointer at the time of painting.
const MARGIN: usize = 64;

unsafe extern "C" {
    /// The end of `.bss` and `.uninit` (cortex-m-rt).
    static __sheap: u32;
    /// The initial stack pointer (cortex-m-rt).
    static _stack_start: u32;
}

fn stack_pointer() -> usize {
    let sp: usize;
    // SAFETY: reads the stack pointer register, nothing else.
    unsafe {
        core::arch::asm!("mov {}, sp", out(reg) sp, options(nomem, nostack, preserves_flags))
    };
    sp
}

fn bottom() -> usize {
    // Only the address of the linker symbol is taken.
    core::ptr::addr_of!(__sheap) as usize
}

fn top() -> usize {
    core::ptr::addr_of!(_stack_start) as usize
}

/// Paints the free stack. Call first thing, before any interrupt is enabled (at reset the
/// NVIC's enables and SysTick are off; `board::init` turns them on).
#[inline(never)]
pub fn paint() {
    let end = stack_pointer() - MARGIN * 4;
    for address in (bottom().next_multiple_of(4)..end).step_by(4) {
        // SAFETY: the words between the statics and the current frame: free RAM that nothing
        // uses yet.
        unsafe { core::ptr::write_volatile(address as *mut u32, PAINT) };
    }
}

/// The most stack used since [`paint`], bytes.
pub fn high_water() -> usize {
    let deepest = (bottom().next_multiple_of(4)..top())
        .step_by(4)
        // SAFETY: the same words, read back.
        .find(|&address| unsafe { core::ptr::read_volatile(address as *const u32) } != PAINT)
        .unwrap_or(top());
    top() - deepest
}
