//! embassy's raw executor in a loop of this firmware's own: it polls the tasks, then sleeps
//! with WFI until an interrupt while nothing is pending, and counts the cycles it slept.
//!
//! embassy's own Cortex-M executor sleeps with WFE, which QEMU 7.2 does not halt on (it spins,
//! and under `-icount` virtual time would then run with the spinning instead of the host's
//! clock). WFI halts the emulated core, and with `-icount sleep=on` virtual time then follows
//! real time: deadlines hold against a device on the host. The sleep is entered with interrupts
//! masked after checking that no task was woken meanwhile (a wake-up sets [`PENDING`] through
//! embassy's `__pender`), so no wake-up is missed; a pending interrupt ends WFI even masked.

use core::cell::Cell;
use core::sync::atomic::{AtomicBool, Ordering};

use critical_section::Mutex;

use embassy_executor::raw;

use crate::board;

/// A task was woken since the last poll.
static PENDING: AtomicBool = AtomicBool::new(true);
/// Core cycles spent asleep in WFI.
static IDLE_CYCLES: Mutex<Cell<u64>> = Mutex::new(Cell::new(0));

#[unsafe(export_name = "__pender")]
fn pender(_context: *mut ()) {
    PENDING.store(true, Ordering::Release);
}

/// Core cycles slept so far.
pub fn idle_cycles() -> u64 {
    critical_section::with(|cs| IDLE_CYCLES.borrow(cs).get())
}

/// Core cycles spent running (not asleep) since `start`, a [`Busy`] snapshot.
#[derive(Clone, Copy)]
pub struct Busy {
    cycles: u64,
    idle: u64,
}

impl Busy {
    /// Now.
    pub fn now() -> Self {
        Self {
            cycles: board::cycles(),
            idle: idle_cycles(),
        }
    }

    /// Instructions run since this snapshot (cycles awake × instructions per cycle under
    /// `-icount shift=0`).
    pub fn instructions(&self) -> u64 {
        let now = Self::now();
        let awake = (now.cycles - self.cycles).saturating_sub(now.idle - self.idle);
        awake * board::INSTRUCTIONS_PER_CYCLE
    }
}

/// Runs `executor` for ever: spawn its tasks with `init` first.
pub fn run(executor: &'static raw::Executor, init: impl FnOnce(embassy_executor::Spawner)) -> ! {
    init(executor.spawner());
    loop {
        PENDING.store(false, Ordering::Release);
        // SAFETY: called from thread mode only, never from the pender.
        unsafe { executor.poll() };
        critical_section::with(|cs| {
            if !PENDING.load(Ordering::Acquire) {
                let before = board::cycles();
                cortex_m::asm::wfi();
                let idle = IDLE_CYCLES.borrow(cs);
                idle.set(idle.get() + (board::cycles() - before));
            }
        });
    }
}
