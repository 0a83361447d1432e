//! `tsloc plan` site files through parsing, validation and the planner.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = tsloc_cli::plan_command::SiteFile::from_json(data) {
        let _ = tsloc_cli::plan_command::run_plan(&file);
    }
});
