//! What the tests against the live site share.

use tsloc::procedures::Record;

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
