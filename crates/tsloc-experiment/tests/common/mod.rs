//! What the tests against the live site share.

use tsloc::procedures::Record;
use tsloc_experiment::{DemoSettings, Devices, start};

/// The numbers of the `tracked` records, in the order they were journalled.
pub(crate) fn tracked_numbers(records: &[Record]) -> Vec<u32> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::Tracked { number, .. } => Some(*number),
            _ => None,
        })
        .collect()
}

/// The default simulated site at `speed` device seconds a real second.
pub(crate) fn live_site(speed: f64) -> Devices {
    let demo = DemoSettings {
        speed,
        ..DemoSettings::default()
    };
    start(&demo.site, &demo).expect("site")
}
