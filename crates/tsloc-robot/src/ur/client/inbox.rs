//! The one bounded inbox both reader threads push into, in arrival order, and what it keeps:
//! samples, controller messages, how each reader ended, the link's statistics.

extern crate std;

use super::reader::ReaderEnd;

use std::collections::VecDeque;
use std::string::String;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use tsloc_time as clock;

use crate::primary::ConfigurationData;
use crate::ur::recipe::UrSample;

/// Items the inbox keeps before it drops the oldest.
pub const INBOX_CAPACITY: usize = 4096;

/// A controller message kept in the inbox.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Message {
    Key {
        title: String,
        text: String,
    },
    RuntimeException {
        line: i32,
        column: i32,
        text: String,
    },
    ErrorCode {
        code: i32,
        level: i32,
        text: String,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub(super) enum Item {
    Sample(UrSample),
    Message(Message),
}

/// Counters of what the readers received.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStatistics {
    /// RTDE data packages received.
    pub samples: u64,
    /// Packages missing by the controller timestamps (gaps longer than 1.5 periods).
    pub missed_samples: u64,
    /// Primary packets received.
    pub primary_packets: u64,
    /// Inbox items dropped because nobody read them.
    pub dropped_items: u64,
}

#[derive(Debug, Default)]
pub(super) struct Inbox {
    pub(super) items: VecDeque<(clock::Instant, Item)>,
    pub(super) latest: Option<(clock::Instant, UrSample)>,
    pub(super) configuration: Option<ConfigurationData>,
    pub(super) rtde_lost: Option<ReaderEnd>,
    pub(super) primary_lost: Option<ReaderEnd>,
    pub(super) stats: LinkStatistics,
}

impl Inbox {
    pub(super) fn push(&mut self, at: clock::Instant, item: Item) {
        if self.items.len() >= INBOX_CAPACITY {
            self.items.pop_front();
            self.stats.dropped_items += 1;
        }
        self.items.push_back((at, item));
    }
}

pub(super) type Shared = Arc<(Mutex<Inbox>, Condvar)>;

pub(super) fn lock(shared: &Shared) -> MutexGuard<'_, Inbox> {
    // A reader thread that panicked leaves its data valid: keep using it.
    shared.0.lock().unwrap_or_else(|p| p.into_inner())
}
