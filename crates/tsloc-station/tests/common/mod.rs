//! A scripted transport that speaks the wire protocol: expected request lines, canned
//! replies, timeouts. It fails loudly when the driver writes something else or leaves
//! expectations unconsumed.
#![allow(dead_code, unreachable_pub)]

use std::collections::VecDeque;

use tsloc_station::SetTimeout;

/// One step of the script.
#[derive(Debug)]
pub enum Step {
    /// The driver must write exactly this line (with CR LF).
    Expect(&'static str),
    /// The instrument sends these bytes.
    Reply(Vec<u8>),
    /// The transport times out on the next read.
    Timeout,
}

/// The transport's error: the bare kind.
pub type MockError = embedded_io::ErrorKind;

#[derive(Debug)]
pub struct Script {
    steps: VecDeque<Step>,
    written: Vec<u8>,
    incoming: VecDeque<u8>,
    /// Every read timeout the driver set, in order.
    pub timeouts: Vec<u32>,
}

impl Script {
    pub fn new(steps: Vec<Step>) -> Self {
        Self {
            steps: steps.into(),
            written: Vec::new(),
            incoming: VecDeque::new(),
            timeouts: Vec::new(),
        }
    }
}

impl Drop for Script {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            assert!(
                self.steps.is_empty(),
                "script left unconsumed: {:?}",
                self.steps
            );
        }
    }
}

impl embedded_io::ErrorType for Script {
    type Error = MockError;
}

impl embedded_io::Write for Script {
    fn write(&mut self, buf: &[u8]) -> Result<usize, MockError> {
        self.written.extend_from_slice(buf);
        while let Some(end) = self.written.windows(2).position(|w| w == b"\r\n") {
            let line: Vec<u8> = self.written.drain(..end + 2).collect();
            match self.steps.pop_front() {
                Some(Step::Expect(expected)) => {
                    assert_eq!(
                        String::from_utf8_lossy(&line),
                        expected,
                        "driver wrote something else"
                    )
                }
                other => panic!(
                    "driver wrote {:?}, script expected {other:?}",
                    String::from_utf8_lossy(&line)
                ),
            }
        }
        // A Sokkia SET request is a bare DC1, a whole request without a line end.
        if self.written == b"\x11"
            && matches!(self.steps.front(), Some(Step::Expect(e)) if *e == "\u{11}")
        {
            self.written.clear();
            self.steps.pop_front();
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), MockError> {
        Ok(())
    }
}

impl embedded_io::Read for Script {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, MockError> {
        if self.incoming.is_empty() {
            match self.steps.pop_front() {
                Some(Step::Reply(bytes)) => self.incoming.extend(bytes),
                Some(Step::Timeout) => return Err(embedded_io::ErrorKind::TimedOut),
                Some(other) => panic!("driver read while the script expected {other:?}"),
                None => return Ok(0),
            }
        }
        let mut n = 0;
        while n < buf.len() {
            let Some(b) = self.incoming.pop_front() else {
                break;
            };
            buf[n] = b;
            n += 1;
        }
        Ok(n)
    }
}

impl SetTimeout for Script {
    fn set_read_timeout(&mut self, timeout: tsloc_station::Duration) {
        self.timeouts.push(timeout.as_millis_u32());
    }
}

pub fn reply(s: &str) -> Step {
    Step::Reply(format!("{s}\r\n").into_bytes())
}
