//! What a call costs on the target: painted stack and instructions counted by SysTick.

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

/// The pattern painted below the stack pointer.
const PAINT: u32 = 0xA5C3_5A3C;
/// How deep below the current stack pointer the paint goes (the RAM is 4 MiB).
const PAINT_DEPTH: usize = 128 * 1024;

/// Runs `f` and returns its result with the bytes of stack it used below the caller's frame:
/// the stack under the current stack pointer is painted with a pattern, `f` runs, and the
/// lowest word that no longer holds the pattern marks its deepest frame. Exact to the word
/// unless `f` happens to write the pattern itself at its lowest word.
#[inline(never)]
pub fn stack_used<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let sp = stack_pointer();
    let bottom = sp - PAINT_DEPTH;
    // SAFETY: the words in [bottom, sp) are below the stack pointer of this frame and above the
    // end of RAM (4 MiB, the stack starts at its top); nothing lives there while no interrupt is
    // enabled, and `f`'s frames that will use them start only after the painting.
    for address in (bottom..sp).step_by(4) {
        unsafe { core::ptr::write_volatile(address as *mut u32, PAINT) };
    }
    let result = f();
    let deepest = (bottom..sp)
        .step_by(4)
        // SAFETY: the same words, read back.
        .find(|&address| unsafe { core::ptr::read_volatile(address as *const u32) } != PAINT)
        .unwrap_or(sp);
    (result, sp - deepest)
}

fn stack_pointer() -> usize {
    let sp: usize;
    // SAFETY: reads the stack pointer register, nothing else.
    unsafe {
        core::arch::asm!("mov {}, sp", out(reg) sp, options(nomem, nostack, preserves_flags))
    };
    sp
}

/// SysTick counting down from 2²⁴ − 1 on the core clock; under `-icount shift=0` the virtual
/// clock advances one nanosecond per instruction, so ticks count instructions in fixed steps.
pub struct InstructionClock {
    /// Owned so that nothing else reconfigures it.
    _syst: SYST,
    /// Instructions per tick, from the calibration loop (×1000, to keep integers).
    milli_instructions_per_tick: u64,
}

/// Iterations of the calibration loop (two instructions each).
const CALIBRATION_LOOPS: u32 = 400_000;

impl InstructionClock {
    /// Starts SysTick and calibrates it against a loop of a known instruction count.
    pub fn start() -> Self {
        let peripherals = cortex_m::Peripherals::take().unwrap_or_else(unreachable_peripherals);
        let mut syst = peripherals.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        let mut clock = Self {
            _syst: syst,
            milli_instructions_per_tick: 1000,
        };
        let before = clock.ticks();
        counted_loop(CALIBRATION_LOOPS);
        let ticks = u64::from(clock.ticks().wrapping_sub(before) & 0x00FF_FFFF).max(1);
        clock.milli_instructions_per_tick = 2 * u64::from(CALIBRATION_LOOPS) * 1000 / ticks;
        clock
    }

    /// Ticks elapsed since start, modulo 2²⁴ (counts up).
    pub fn ticks(&self) -> u32 {
        0x00FF_FFFF - SYST::get_current()
    }

    /// Instructions in `ticks` (which must be below 2²⁴, ~670 M instructions).
    pub fn instructions(&self, ticks: u32) -> u64 {
        u64::from(ticks & 0x00FF_FFFF) * self.milli_instructions_per_tick / 1000
    }

    /// The calibration, instructions per tick.
    pub fn instructions_per_tick(&self) -> f64 {
        self.milli_instructions_per_tick as f64 / 1000.0
    }
}

fn unreachable_peripherals() -> cortex_m::Peripherals {
    // `take` fails only when called twice; this program calls it once.
    cortex_m_semihosting::hprintln!("error=peripherals taken twice");
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}

/// `n` iterations of `subs; bne`: 2n instructions.
#[inline(never)]
fn counted_loop(n: u32) {
    // SAFETY: a register-only loop.
    unsafe {
        core::arch::asm!(
            "1:",
            "subs {0}, {0}, #1",
            "bne 1b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}
