//! `tsloc solve` input (JSON object or JSON Lines) through parsing, validation and the solver.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for outcome in tsloc::solve_command::run_all(data) {
        let _ = tsloc::solve_command::outcome_json(&outcome);
    }
});
