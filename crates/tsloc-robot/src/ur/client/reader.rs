//! The reader threads: whole RTDE frames and primary packets from their sockets (reassembled
//! by the no_std [`FrameAssembler`]), decoded and pushed into the inbox, draining always.

extern crate std;

use super::inbox::{Item, Message, Shared, lock};

use std::boxed::Box;
use std::io::Read;
use std::net::TcpStream;
use std::string::{String, ToString};
use std::thread::JoinHandle;
use std::vec::Vec;

use std::{format, vec};
use tsloc_time::host::SinceStart;

use crate::assembler::{FrameAssembler, FrameLength, primary_packet_length};
use crate::primary::{
    MAX_PACKET, ROBOT_MESSAGE, ROBOT_STATE, RobotMessage, RobotState, decode_robot_message,
    decode_robot_state,
};
use crate::rtde::{Reply, decode_reply};
use crate::ur::recipe::{OUTPUT_TYPES, UrSample};

/// Whole frames (RTDE frames, primary packets) from a blocking stream, reassembled by the
/// no_std [`FrameAssembler`]; one reader serves both interfaces.
pub(super) struct FrameStream<const N: usize> {
    pub(super) stream: TcpStream,
    pub(super) frames: Box<FrameAssembler<N>>,
    pub(super) chunk: Vec<u8>,
    /// Bytes read but not yet taken by the assembler.
    pub(super) unread: core::ops::Range<usize>,
    /// The frame handed out last, dropped at the next call.
    pub(super) handed: bool,
    /// What a frame is called in errors.
    pub(super) what: &'static str,
}

/// Longest RTDE frame the client takes (its replies and data packages are far shorter).
pub(super) const RTDE_MAX_FRAME: usize = 8192;

impl<const N: usize> FrameStream<N> {
    pub(super) fn new(stream: TcpStream, length: FrameLength, what: &'static str) -> Self {
        Self {
            stream,
            frames: Box::new(FrameAssembler::new(length)),
            chunk: vec![0; 8192],
            unread: 0..0,
            handed: false,
            what,
        }
    }

    /// The next whole frame (the previous one is dropped); `Ok(None)` at a read timeout.
    pub(super) fn next(&mut self) -> std::io::Result<Option<&[u8]>> {
        if std::mem::take(&mut self.handed) {
            self.frames.pop();
        }
        loop {
            let complete = self.frames.frame().map_err(|e| {
                std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("{}: {e}", self.what),
                )
            })?;
            if complete.is_some() {
                break;
            }
            if !self.unread.is_empty() {
                let taken = self
                    .frames
                    .push(self.chunk.get(self.unread.clone()).unwrap_or(&[]));
                self.unread.start += taken;
                continue;
            }
            match self.stream.read(&mut self.chunk) {
                Ok(0) => {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "closed by the controller",
                    ));
                }
                Ok(n) => self.unread = 0..n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        self.handed = true;
        Ok(self.frames.frame().ok().flatten())
    }
}

pub(super) fn spawn_rtde_reader(
    mut reader: FrameStream<RTDE_MAX_FRAME>,
    recipe: u8,
    shared: Shared,
    epoch: SinceStart,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        // The controller's period as its timestamps show it (the smallest gap seen; a
        // simulated controller may run its clock faster than the host's): a gap of k periods
        // means k − 1 packages were not received.
        let mut period: Option<f64> = None;
        let mut last_time: Option<f64> = None;
        let outcome = loop {
            let frame = match reader.next() {
                Ok(Some(f)) => f,
                Ok(None) => continue,
                Err(e) => break ReaderEnd::of(&e),
            };
            let sample = match decode_reply(frame) {
                Ok((Reply::Data { recipe_id, values }, _)) if recipe_id == recipe => {
                    match UrSample::decode(OUTPUT_TYPES, values) {
                        Ok(s) => s,
                        Err(e) => break ReaderEnd::garbled(format!("data package: {e}")),
                    }
                }
                Ok(_) => continue,
                Err(e) => break ReaderEnd::garbled(format!("RTDE frame: {e}")),
            };
            let t = epoch.now();
            let mut inbox = lock(&shared);
            inbox.stats.samples += 1;
            if let Some(prev) = last_time {
                let dt = sample.timestamp - prev;
                if dt > 0.0 && period.is_none_or(|p| dt < p * 0.75) {
                    period = Some(dt);
                }
                let gap = period.map_or(1.0, |p| (dt / p).round());
                if gap > 1.5 {
                    inbox.stats.missed_samples += gap as u64 - 1;
                }
            }
            last_time = Some(sample.timestamp);
            inbox.latest = Some((t, sample));
            inbox.push(t, Item::Sample(sample));
            drop(inbox);
            shared.1.notify_all();
        };
        lock(&shared).rtde_lost = Some(outcome);
        shared.1.notify_all();
    })
}

/// Why a reader thread ended: the link failed or closed, or the controller sent what its
/// protocol does not allow (a frame too large, a package that does not decode).
#[derive(Debug, Clone)]
pub(super) struct ReaderEnd {
    pub(super) detail: String,
    pub(super) garbled: bool,
}

impl ReaderEnd {
    /// From the stream's error: `InvalidData` is a malformed frame, anything else the link.
    pub(super) fn of(e: &std::io::Error) -> Self {
        Self {
            detail: e.to_string(),
            garbled: e.kind() == std::io::ErrorKind::InvalidData,
        }
    }

    pub(super) fn garbled(detail: String) -> Self {
        Self {
            detail,
            garbled: true,
        }
    }
}

pub(super) fn spawn_primary_reader(
    stream: TcpStream,
    shared: Shared,
    epoch: SinceStart,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut packets =
            FrameStream::<MAX_PACKET>::new(stream, primary_packet_length, "primary packet");
        let outcome = loop {
            let packet = match packets.next() {
                Ok(Some(p)) => p,
                Ok(None) => continue,
                Err(e) => break ReaderEnd::of(&e),
            };
            let t = epoch.now();
            let mut inbox = lock(&shared);
            inbox.stats.primary_packets += 1;
            match packet.get(4) {
                Some(&ROBOT_STATE) => {
                    if let Ok(RobotState {
                        configuration: Some(c),
                        ..
                    }) = decode_robot_state(packet)
                    {
                        inbox.configuration = Some(c);
                    }
                }
                Some(&ROBOT_MESSAGE) => {
                    if let Some(m) = message_of(packet) {
                        inbox.push(t, Item::Message(m));
                    }
                }
                _ => {}
            }
            drop(inbox);
            shared.1.notify_all();
        };
        lock(&shared).primary_lost = Some(outcome);
        shared.1.notify_all();
    })
}

/// The messages of a ROBOT_MESSAGE packet that a move acts on.
pub(super) fn message_of(packet: &[u8]) -> Option<Message> {
    match decode_robot_message(packet).ok()?.2 {
        RobotMessage::Key { title, text, .. } => Some(Message::Key {
            title: title.to_string(),
            text: text.to_string(),
        }),
        RobotMessage::RuntimeException { line, column, text } => Some(Message::RuntimeException {
            line,
            column,
            text: text.to_string(),
        }),
        RobotMessage::ErrorCode {
            code, level, text, ..
        } => Some(Message::ErrorCode {
            code,
            level,
            text: text.to_string(),
        }),
        _ => None,
    }
}
