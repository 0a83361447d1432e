//! `tsloc plan` site files through parsing, validation and the planner.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = tsloc::plan_file::SiteFile::from_json(data) {
        let _ = tsloc::plan_file::run_plan(&file);
    }
});
