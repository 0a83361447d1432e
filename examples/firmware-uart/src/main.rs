//! tsloc on a Cortex-M4F (QEMU `mps2-an386`) under embassy's executor: the async GeoCOM driver
//! over the board's CMSDK UART to a virtual station on the host, the robot played by a helper
//! on the host over the second UART, the ML registration on the MCU, defmt over semihosting.
//!
//! The semihosting command line picks the run: `setup` (the default) identifies the
//! instrument, measures the helper's planned points and registers the base
//! ([`setup`]); `faults` runs the wire-fault scenario against `tsloc sim station --fault …`
//! ([`faults`]). Every result is a defmt line `key=value`; `run-qemu.sh` decodes them with
//! `defmt-print` and checks them, with the flash and RAM from the ELF.
#![no_std]
#![no_main]

mod board;
mod executor;
mod faults;
mod robot_link;
mod setup;
mod stack;
mod uart;

use core::mem::MaybeUninit;

use cortex_m_rt::entry;
use defmt::info;
use defmt_semihosting as _;
use embassy_executor::raw;
use static_cell::StaticCell;

/// Which run the command line asks for.
#[derive(Clone, Copy, PartialEq, Eq, defmt::Format)]
enum Mode {
    /// One setup against `tsloc sim site` and the robot helper.
    Setup,
    /// The wire-fault scenario against `tsloc sim station --fault …`.
    Faults,
}

/// The baud rate of both UARTs.
const BAUD: u32 = 115_200;

static EXECUTOR: StaticCell<raw::Executor> = StaticCell::new();

#[entry]
fn main() -> ! {
    stack::paint();
    let mode = mode();
    info!("mode={}", mode);
    let board = board::init(BAUD);
    let executor = EXECUTOR.init(raw::Executor::new(core::ptr::null_mut()));
    executor::run(executor, |spawner| match app(board, mode) {
        Ok(token) => spawner.spawn(token),
        Err(_) => fail("the task could not be spawned"),
    })
}

/// The mode named by the semihosting command line's last word (`setup` when none).
fn mode() -> Mode {
    let mut buf = [MaybeUninit::<u8>::uninit(); 128];
    let Ok(line) = semihosting::sys::arm_compat::sys_get_cmdline_uninit(&mut buf) else {
        return Mode::Setup;
    };
    match line.split(|&b| b == b' ').next_back() {
        Some(b"faults") => Mode::Faults,
        _ => Mode::Setup,
    }
}

#[embassy_executor::task]
async fn app(board: board::Board, mode: Mode) {
    let ok = match mode {
        Mode::Setup => match setup::run(board.station, board.robot).await {
            Ok(report) => {
                info!("points_missed={}", report.missed);
                report.solved && report.measured >= 3
            }
            Err(_) => false,
        },
        Mode::Faults => faults::run(board.station).await,
    };
    info!("stack_bytes={}", stack::high_water());
    info!("firmware_ok={}", u8::from(ok));
    semihosting::process::exit(if ok { 0 } else { 1 });
}

/// Logs `why` and ends the emulation with a failure.
pub fn fail(why: &'static str) -> ! {
    defmt::error!("error={=str}", why);
    semihosting::process::exit(1)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    match info.location() {
        Some(at) => defmt::error!("error=panic at {=str}:{}", at.file(), at.line()),
        None => defmt::error!("error=panic"),
    }
    semihosting::process::exit(1)
}
