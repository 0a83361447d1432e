//! `tsloc solve` input (JSON object or JSON Lines) through the streaming reader the command
//! uses, parsing, validation, the solver and the JSON rendering.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = tsloc::problem_stream::solve_stream(data, |outcome| {
        let _ = tsloc::outcome::outcome_json(outcome);
        Ok(())
    });
});
