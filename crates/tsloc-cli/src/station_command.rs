//! `tsloc station` and `tsloc trace replay`: talk to a real instrument over serial or TCP
//! (optionally recording a trace), and decode a recorded trace.

use crate::exit::{self, device_code, fail};
use crate::input::read_text;
use anyhow::Result;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tsloc_station::host::Parity;

use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::time::Duration;

use serde_json::{Value, json};
use tsloc_station::described::{
    ChecksumAlgorithm, Description, checksum_of, parse_record, topcon_gts,
};
use tsloc_station::framer::{Framed, LineFramer};
use tsloc_station::geocom::{codes, parse_reply, parse_request};
use tsloc_station::gsi::{OnlineReply, parse_online_reply};
use tsloc_station::host::{
    Direction, Explain, HostPort, Recorder, SerialSettings, TraceRecord, escape,
};
use tsloc_station::sokkia::parse_set_reply;
use tsloc_station::{
    InstrumentInfo, Observation, SearchWindow, SetTimeout, StationError as _, TotalStation,
};

use tsloc::choice::Protocol;
use tsloc::station::{StationDriver, StationFailure, StationSettings};

use crate::failure::DeviceFailure;

/// How to reach the instrument.
#[derive(Debug, Clone)]
pub struct Connection {
    /// A serial device path or `tcp:HOST:PORT`.
    pub port: String,
    /// Serial settings.
    pub serial: SerialSettings,
    /// Protocol.
    pub protocol: Protocol,
    /// A described instrument, instead of the protocol.
    pub description: Option<Description>,
    /// Default timeout.
    pub timeout: Duration,
    /// Record every byte into this trace file.
    pub record: Option<std::path::PathBuf>,
}

/// The instrument's transport: the port itself, or the port with every byte recorded.
enum StationPort {
    Direct(HostPort),
    Recorded(Recorder<HostPort, BufWriter<File>>),
}

impl embedded_io::ErrorType for StationPort {
    type Error = std::io::Error;
}

impl embedded_io::Read for StationPort {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        match self {
            StationPort::Direct(p) => p.read(buf),
            StationPort::Recorded(r) => r.read(buf),
        }
    }
}

impl embedded_io::Write for StationPort {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        match self {
            StationPort::Direct(p) => p.write(buf),
            StationPort::Recorded(r) => r.write(buf),
        }
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        match self {
            StationPort::Direct(p) => p.flush(),
            StationPort::Recorded(r) => r.flush(),
        }
    }
}

impl SetTimeout for StationPort {
    fn set_read_timeout(&mut self, timeout: tsloc_station::Duration) {
        match self {
            StationPort::Direct(p) => p.set_read_timeout(timeout),
            StationPort::Recorded(r) => r.set_read_timeout(timeout),
        }
    }
}

/// The instrument opened on its port (recording when asked), through the one opener every
/// command uses.
fn open(c: &Connection) -> Result<StationDriver<StationPort>, DeviceFailure> {
    let port = HostPort::open(&c.port, &c.serial, c.timeout)
        .map_err(|e| DeviceFailure::Unreachable(format!("{}: {e}", c.port)))?;
    let port = match &c.record {
        None => StationPort::Direct(port),
        Some(path) => {
            let file = File::create(path)
                .map_err(|e| DeviceFailure::Unreachable(format!("{}: {e}", path.display())))?;
            let comment = match &c.description {
                Some(d) => format!("tsloc station, port {}, described: {}", c.port, d.name),
                None => format!("tsloc station, port {}, protocol {}", c.port, c.protocol),
            };
            let recorder = Recorder::new(port, BufWriter::new(file), &comment)
                .map_err(|e| DeviceFailure::Unreachable(format!("{}: {e}", path.display())))?;
            StationPort::Recorded(recorder)
        }
    };
    let settings = StationSettings {
        protocol: c.protocol,
        timeout_ms: Some(u32::try_from(c.timeout.as_millis()).unwrap_or(u32::MAX)),
        leading_lf: true,
        clock: Some(tsloc_station::host::unix_now),
    };
    match &c.description {
        None => Ok(StationDriver::new(port, &settings)),
        Some(d) => StationDriver::described(port, d.clone(), &settings)
            .map_err(|(invalid, _)| DeviceFailure::Unreachable(invalid.to_string())),
    }
}

/// The driver's failure with its kind, in the operating system's words for an I/O error.
fn failed(e: StationFailure<std::io::Error>) -> DeviceFailure {
    DeviceFailure::Station(tsloc::procedures::DeviceFailure::new(e.kind(), e.explain()))
}

/// `tsloc station info`.
pub fn info(c: &Connection) -> Result<InstrumentInfo, DeviceFailure> {
    open(c)?.identify().map_err(failed)
}

/// `tsloc station measure`: fine-adjust with ATR when the instrument has it, then measure once.
pub fn measure(c: &Connection) -> Result<(InstrumentInfo, Observation), DeviceFailure> {
    let mut s = open(c)?;
    let info = s.identify().map_err(failed)?;
    if info.capabilities.atr {
        s.acquire(SearchWindow { hz: 0.01, v: 0.01 })
            .map_err(failed)?;
    }
    Ok((info, s.measure().map_err(failed)?))
}

/// The instrument as JSON.
pub fn info_json(i: &InstrumentInfo) -> Value {
    let v = |v: &tsloc_station::Version| format!("{}.{}.{}", v.release, v.version, v.subversion);
    json!({"name": i.name.as_str(), "serial": i.serial, "firmware": v(&i.firmware), "protocol_version": v(&i.protocol),
           "family": i.family,
           "capabilities": {"motorised": i.capabilities.motorised, "atr": i.capabilities.atr,
                            "reflectorless": i.capabilities.reflectorless, "power_search": i.capabilities.power_search}})
}

/// A measurement as JSON (radians, metres).
pub fn observation_json(o: &Observation) -> Value {
    json!({"hz": o.hz, "v": o.v, "sd": o.sd, "quality": format!("{:?}", o.quality),
           "instrument_time_ms": o.instrument_time_ms, "host_time_ms": o.host_time_ms})
}

/// A measurement for people.
pub fn observation_text(o: &Observation) -> String {
    let gon = |r: f64| r * 200.0 / std::f64::consts::PI;
    let sd =
        o.sd.map_or("no distance".to_string(), |d| format!("{d:.4} m"));
    format!(
        "Hz {:.6} rad ({:.5} gon)  V {:.6} rad ({:.5} gon)  slope distance {sd}  quality {:?}\n",
        o.hz,
        gon(o.hz),
        o.v,
        gon(o.v),
        o.quality
    )
}

/// One decoded line of a trace.
fn decode_line(direction: Direction, line: &[u8]) -> String {
    match direction {
        Direction::ToDevice => match parse_request(line) {
            Ok(r) => match r.transaction {
                Some(id) => format!("GeoCOM request RPC {} id {id}", r.rpc),
                None => format!("GeoCOM request RPC {} without an id", r.rpc),
            },
            Err(_) if line == b"\x11" => "Sokkia SET measure request".into(),
            Err(_) if line == b"\x06006" => "Topcon GTS acknowledgement (of a record)".into(),
            Err(_) => match topcon_command(line) {
                Some(command) => format!("Topcon GTS command {command}"),
                None => format!("command \"{}\"", escape(line)),
            },
        },
        Direction::FromDevice => {
            if let Ok(r) = parse_reply(line) {
                let name = codes::lookup(r.rc).map_or("unknown", |c| c.name);
                return format!(
                    "GeoCOM reply id {} RC {} ({name}), {} parameter(s)",
                    r.transaction,
                    r.rc,
                    r.param_count()
                );
            }
            if let Ok(o) = parse_set_reply(line) {
                return format!("Sokkia SET reply: {}", observation_text(&o).trim_end());
            }
            if line == b"\x06006" {
                return "Topcon GTS acknowledgement".into();
            }
            if let Ok(o) = parse_record(&topcon_gts(), line) {
                return format!("Topcon GTS record: {}", observation_text(&o).trim_end());
            }
            match parse_online_reply(line) {
                Ok(OnlineReply::Ack) => "GSI Online: acknowledged".into(),
                Ok(OnlineReply::Warning(c)) => format!("GSI Online warning {c}"),
                Ok(OnlineReply::Error(c)) => format!("GSI Online error {c}"),
                Ok(OnlineReply::Data(b)) => format!("GSI block, {} word(s)", b.words().count()),
                Err(_) => format!("not a reply of a known protocol: \"{}\"", escape(line)),
            }
        }
        Direction::Timeout => "read timed out".into(),
    }
}

/// A Topcon GTS command whose last three digits are the XOR of the rest (`Z34093` → `Z34`).
fn topcon_command(line: &[u8]) -> Option<String> {
    let (command, bcc) = line.split_at_checked(line.len().checked_sub(3)?)?;
    let xor = checksum_of(ChecksumAlgorithm::Xor, command);
    (!command.is_empty() && bcc == format!("{xor:03}").as_bytes())
        .then(|| String::from_utf8_lossy(command).into_owned())
}

/// Decodes a trace's exchanges line by line, per direction; one JSON value or text line each.
pub fn replay(records: &[TraceRecord], json: bool) -> String {
    let mut framers = (LineFramer::<4096>::new(), LineFramer::<4096>::new());
    let mut out = ReplayOutput {
        text: String::new(),
        json,
    };
    let mut last_time = 0.0;
    for r in records {
        last_time = r.time;
        if r.direction == Direction::Timeout {
            // The driver drops a partial line at a timeout: so does the replay, showing it.
            out.partial(r.time, Direction::FromDevice, &mut framers.1);
            out.line(r.time, Direction::Timeout, b"", false);
            continue;
        }
        let framer = if r.direction == Direction::ToDevice {
            &mut framers.0
        } else {
            &mut framers.1
        };
        for &b in &r.bytes {
            // A Sokkia SET request is a bare DC1: a whole request on its own.
            if r.direction == Direction::ToDevice && b == 0x11 && framer.pending().is_empty() {
                out.line(r.time, r.direction, b"\x11", false);
                continue;
            }
            // A Topcon GTS message ends in ETX (CR LF after it, where sent, ends nothing more).
            if b == 0x03 {
                let message = framer.pending().to_vec();
                framer.reset();
                out.line(r.time, r.direction, &message, false);
                continue;
            }
            match framer.push(b) {
                Framed::Line(line) if !line.is_empty() => {
                    let line = line.to_vec();
                    out.line(r.time, r.direction, &line, false);
                }
                Framed::Overflow => out.line(r.time, r.direction, b"<line too long>", false),
                _ => {}
            }
        }
    }
    out.partial(last_time, Direction::ToDevice, &mut framers.0);
    out.partial(last_time, Direction::FromDevice, &mut framers.1);
    out.text
}

/// The replay's rendering, one JSON value or text line per decoded line.
struct ReplayOutput {
    text: String,
    json: bool,
}

impl ReplayOutput {
    fn line(&mut self, time: f64, direction: Direction, line: &[u8], partial: bool) {
        let decoded = if partial {
            format!(
                "no line end: {} byte(s) that never became a line",
                line.len()
            )
        } else {
            decode_line(direction, line)
        };
        let dir = match direction {
            Direction::ToDevice => ">",
            Direction::FromDevice => "<",
            Direction::Timeout => "!",
        };
        if self.json {
            let v = json!({"time": time, "direction": dir, "raw": escape(line), "decoded": decoded,
                           "partial": partial});
            let _ = writeln!(self.text, "{v}");
        } else {
            let _ = writeln!(
                self.text,
                "{time:>10.6} {dir} {:<40} {decoded}",
                escape(line)
            );
        }
    }

    /// Shows the bytes a framer holds without a line end (a trickling device, a torn reply)
    /// instead of dropping them, and empties it.
    fn partial(&mut self, time: f64, direction: Direction, framer: &mut LineFramer<4096>) {
        if !framer.pending().is_empty() {
            let pending = framer.pending().to_vec();
            self.line(time, direction, &pending, true);
        }
        framer.reset();
    }
}

/// `tsloc station`'s actions.
#[derive(clap::Subcommand)]
pub enum StationAction {
    /// Name, serial, firmware, family, capabilities.
    Info(StationArgs),
    /// Fine-adjust with ATR when the instrument has it, then measure once: Hz, V, slope distance.
    Measure(StationArgs),
    /// Find the instrument's protocol and serial settings by itself (GeoCOM, GSI Online, Topcon
    /// GTS, Sokkia SET, description files), sending only queries that change nothing on it and
    /// move nothing.
    Probe(crate::probe_command::ProbeArgs),
}

/// `tsloc trace`'s actions.
#[derive(clap::Subcommand)]
pub enum TraceAction {
    /// Decode the exchanges of a trace recorded with --record.
    Replay {
        /// The trace file.
        file: PathBuf,
        /// One JSON line per decoded line.
        #[arg(long)]
        json: bool,
    },
}

/// The station's link (port, serial settings, protocol, timeout) and the output form.
#[derive(clap::Args)]
pub struct StationArgs {
    /// Serial device (e.g. /dev/ttyUSB0) or tcp:HOST:PORT.
    #[arg(long)]
    pub port: String,
    /// Baud rate (default: 19200; a described instrument's own, 1200 for Topcon GTS).
    #[arg(long)]
    pub baud: Option<u32>,
    /// Data bits, 5-8 (default: 8; a described instrument's own, 7 for Topcon GTS).
    #[arg(long)]
    pub data_bits: Option<u8>,
    /// Parity (default: none; a described instrument's own, even for Topcon GTS).
    #[arg(long, value_enum)]
    pub parity: Option<ParityArg>,
    /// Stop bits, 1 or 2 (default: 1; a described instrument's own).
    #[arg(long)]
    pub stop_bits: Option<u8>,
    /// Protocol.
    #[arg(long, value_enum, default_value_t = Protocol::Geocom)]
    pub protocol: Protocol,
    /// A described instrument: its description file (TOML; see docs/stations.md), instead of
    /// --protocol.
    #[arg(long, conflicts_with = "protocol")]
    pub description: Option<PathBuf>,
    /// Timeout of ordinary commands, seconds (positioning and search take longer).
    #[arg(long, default_value_t = 3.0)]
    pub timeout: f64,
    /// Record every byte into this trace file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Serial parity on the command line (the station crate's `Parity` has no clap: it builds
/// without std).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ParityArg {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
    /// Odd parity.
    Odd,
}

impl StationArgs {
    /// The connection the arguments name; a timeout out of range is refused.
    pub fn connection(&self) -> Result<Connection> {
        let protocol = self.protocol;
        let description = self
            .description
            .as_deref()
            .map(crate::input::read_description)
            .transpose()?;
        // A described instrument's own settings, the GeoCOM default otherwise; each flag wins.
        let defaults = match (&description, protocol) {
            (Some(d), _) => d.serial,
            (None, Protocol::Topcon) => tsloc_station::described::topcon_gts().serial,
            (None, Protocol::Sokkia) => {
                tsloc_station::described::sokkia_set(Default::default()).serial
            }
            (None, _) => SerialSettings::default(),
        };
        let parity = self.parity.map_or(defaults.parity, |p| match p {
            ParityArg::None => Parity::None,
            ParityArg::Even => Parity::Even,
            ParityArg::Odd => Parity::Odd,
        });
        anyhow::ensure!(
            self.timeout.is_finite() && self.timeout > 0.0 && self.timeout <= MAX_TIMEOUT_S,
            "--timeout {} must be a number of seconds in (0, {MAX_TIMEOUT_S}]",
            self.timeout
        );
        Ok(Connection {
            port: self.port.clone(),
            serial: SerialSettings {
                baud: self.baud.unwrap_or(defaults.baud),
                data_bits: self.data_bits.unwrap_or(defaults.data_bits),
                parity,
                stop_bits: self.stop_bits.unwrap_or(defaults.stop_bits),
            },
            protocol,
            description,
            timeout: std::time::Duration::from_secs_f64(self.timeout),
            record: self.record.clone(),
        })
    }
}

/// Longest `--timeout`, seconds (an hour; a command's deadline, not a session's).
pub const MAX_TIMEOUT_S: f64 = 3600.0;

/// Runs `tsloc station info` or `tsloc station measure`.
pub fn execute(action: StationAction) -> Result<ExitCode> {
    let (args, measure) = match action {
        StationAction::Probe(args) => return crate::probe_command::run(args),
        StationAction::Info(a) => (a, false),
        StationAction::Measure(a) => (a, true),
    };
    let c = args.connection()?;
    let mut out = std::io::stdout().lock();
    let result = if measure {
        crate::station_command::measure(&c).map(|(info, o)| {
            if args.json {
                format!("{}\n", crate::station_command::observation_json(&o))
            } else {
                format!(
                    "{}: {}",
                    info.name,
                    crate::station_command::observation_text(&o)
                )
            }
        })
    } else {
        crate::station_command::info(&c).map(|info| {
            let j = crate::station_command::info_json(&info);
            if args.json {
                format!("{j}\n")
            } else {
                format!("{}\n", serde_json::to_string_pretty(&j).unwrap_or_default())
            }
        })
    };
    match result {
        Ok(text) => write!(out, "{text}")?,
        Err(e) => {
            return Err(fail(device_code(&e), anyhow::anyhow!("{}: {e}", c.port)));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `tsloc trace replay`: the trace decoded exchange by exchange.
pub fn execute_trace(action: TraceAction) -> Result<ExitCode> {
    let TraceAction::Replay { file, json } = action;
    let text = read_text(&file)?;
    let records = tsloc_station::host::parse_trace(&text)
        .map_err(|e| fail(exit::CONTENT, anyhow::anyhow!("{}: {e}", file.display())))?;
    write!(
        std::io::stdout().lock(),
        "{}",
        crate::station_command::replay(&records, json)
    )?;
    Ok(ExitCode::SUCCESS)
}
