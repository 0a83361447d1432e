//! tsloc on a Cortex-M4F (QEMU `mps2-an386`), without std or an allocator.
//!
//! 1. The GeoCOM driver identifies an instrument and measures one point against a recorded trace
//!    (`fixtures/geocom-pty-identify-measure.trace`) replayed from flash.
//! 2. The ML solver registers a robot base from twelve measured points, one of them a 20 mm
//!    blunder it must reject.
//! 3. Tracking: a device clock mapped onto the host's from 200 exchanges, and the kinematic
//!    registration of a 10 s sweep sampled at 6 Hz with its stamps 20 ms early (the pose and
//!    the time offset).
//!
//! It prints one `key=value` per line over semihosting: what was decoded, and what it cost —
//! the stack each part used (painted stack: the words below the stack pointer are filled with a
//! pattern first and the lowest overwritten word is found afterwards) and the instructions of
//! the solve (SysTick under QEMU's `-icount shift=0`, calibrated against a loop of known
//! length). `run-qemu.sh` adds the flash size from the ELF and checks the budgets.
#![no_std]
#![no_main]

mod cost;
mod fixed;
mod scene;
mod tracking;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use fixed::fixed;
use tsloc_station::geocom::Quality;
use tsloc_station::geocom::{Framing, GeoCom, Timeouts};
use tsloc_station::trace::{Replay, parse_trace_fixed};
use tsloc_station::{StationError, TotalStation};

/// The recorded session, kept in flash.
const TRACE: &str = include_str!("../../../fixtures/geocom-pty-identify-measure.trace");

#[entry]
fn main() -> ! {
    let ok = run();
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    #[allow(clippy::empty_loop)]
    loop {}
}

fn run() -> bool {
    let clock = cost::InstructionClock::start();
    hprintln!("insns_per_tick={}", fixed(clock.instructions_per_tick(), 3));

    // 1. The GeoCOM driver against the replayed trace.
    let records = match parse_trace_fixed::<24, 128>(TRACE) {
        Ok(records) => records,
        Err(e) => {
            hprintln!("error=trace line {}", e.line);
            return false;
        }
    };
    let mut station = GeoCom::new(
        Replay::new(records, 16),
        Framing::default(),
        Timeouts::default(),
    );
    let (result, stack_measure) = cost::stack_used(|| {
        let info = station.identify()?;
        let observation = station.measure()?;
        Ok::<_, tsloc_station::geocom::DriverError<_>>((info, observation))
    });
    let (info, observation) = match result {
        Ok(v) => v,
        Err(e) => {
            hprintln!("error=geocom {:?}", e.kind());
            return false;
        }
    };
    let replay_finished = station.into_inner().is_finished();
    hprintln!("identify_name={}", info.name);
    hprintln!("identify_serial={}", info.serial);
    hprintln!("hz_rad={}", fixed(observation.hz, 9));
    hprintln!("v_rad={}", fixed(observation.v, 9));
    hprintln!("sd_m={}", fixed(observation.sd.unwrap_or(f64::NAN), 6));
    hprintln!(
        "quality_full={}",
        u8::from(observation.quality == Quality::Full)
    );
    hprintln!("replay_finished={}", u8::from(replay_finished));
    hprintln!("stack_measure_bytes={}", stack_measure);

    // 2. The ML registration of the example's twelve points.
    let pairs = scene::measured_points();
    let config = scene::solver_config();
    let start = clock.ticks();
    let (solved, stack_solve) = cost::stack_used(|| scene::register(&pairs, &config));
    let solve_ticks = clock.ticks().wrapping_sub(start);
    let solve_ok = match solved {
        Ok(report) => {
            hprintln!("solve_points={}", pairs.len());
            hprintln!("solve_rejected={}", report.rejected);
            hprintln!("solve_error_mm={}", fixed(report.error_mm, 3));
            hprintln!("solve_sigma0={}", fixed(report.sigma0, 3));
            report.ok()
        }
        Err(e) => {
            // Errors print their kind, not their Display (its texts and number formatting are
            // kilobytes of flash); firmware that logs them whole uses their defmt form, which the
            // host formats.
            hprintln!("error=solve {} point {:?}", e.kind(), e.point());
            false
        }
    };
    hprintln!("solve_ok={}", u8::from(solve_ok));
    hprintln!("stack_solve_bytes={}", stack_solve);
    hprintln!("solve_instructions={}", clock.instructions(solve_ticks));

    // 3. Tracking: the clock mapping, then the kinematic registration.
    let start = clock.ticks();
    let (mapped, stack_clock) = cost::stack_used(tracking::map_clock);
    let clock_ticks = clock.ticks().wrapping_sub(start);
    let clock_ok = match mapped {
        Ok(error_ms) => {
            hprintln!("clock_exchanges={}", tracking::EXCHANGES);
            hprintln!("clock_error_ms={}", fixed(error_ms, 3));
            libm::fabs(error_ms) < 1.0
        }
        Err(e) => {
            hprintln!("error=clock {}", e.kind());
            false
        }
    };
    hprintln!("clock_ok={}", u8::from(clock_ok));
    hprintln!("stack_clock_bytes={}", stack_clock);
    hprintln!("clock_instructions={}", clock.instructions(clock_ticks));
    let (track, samples, kinematic_config) =
        (tracking::track(), tracking::samples(), tracking::config());
    let start = clock.ticks();
    let (fitted, stack_kinematic) =
        cost::stack_used(|| tracking::register(&track, &samples, &kinematic_config));
    let kinematic_ticks = clock.ticks().wrapping_sub(start);
    let kinematic_ok = match fitted {
        Ok(k) => {
            hprintln!("kinematic_samples={}", samples.len());
            hprintln!("kinematic_offset_ms={}", fixed(k.offset_ms, 3));
            hprintln!("kinematic_offset_sigma_ms={}", fixed(k.offset_sigma_ms, 3));
            hprintln!("kinematic_error_mm={}", fixed(k.error_mm, 3));
            libm::fabs(k.offset_ms - tracking::OFFSET_S * 1e3) < 1.0 && k.error_mm < 5.0
        }
        Err(e) => {
            hprintln!("error=kinematic {}", e.kind());
            false
        }
    };
    hprintln!("kinematic_ok={}", u8::from(kinematic_ok));
    hprintln!("stack_kinematic_bytes={}", stack_kinematic);
    hprintln!(
        "kinematic_instructions={}",
        clock.instructions(kinematic_ticks)
    );
    replay_finished && solve_ok && clock_ok && kinematic_ok && observation.quality == Quality::Full
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    match info.location() {
        Some(at) => hprintln!("error=panic at {}:{}", at.file(), at.line()),
        None => hprintln!("error=panic"),
    }
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}
