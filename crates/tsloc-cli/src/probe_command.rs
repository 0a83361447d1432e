//! `tsloc station probe`: finds the instrument's protocol and serial settings by itself, and
//! says how `tsloc station` and the site file take them.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use serde_json::json;
use tsloc_station::described::{sokkia_set, topcon_gts};
use tsloc_station::host::probe::{Attempt, Found, Heard, ProbeReport, probe};
use tsloc_station::probe::ProbeProtocol;
use tsloc_station::sokkia::RequestFraming;

use crate::exit::{self, fail};
use crate::input::read_description;

/// `tsloc station probe`'s arguments.
#[derive(clap::Args)]
pub struct ProbeArgs {
    /// Serial device (e.g. /dev/ttyUSB0) or tcp:HOST:PORT (then only each protocol's first
    /// setting is tried).
    #[arg(long)]
    pub port: String,
    /// Also look for the instrument this description file describes (repeatable), after the
    /// built-in protocols and before Sokkia SET.
    #[arg(long)]
    pub description: Vec<PathBuf>,
    /// Write JSON instead of text (progress still goes to stderr).
    #[arg(long)]
    pub json: bool,
}

/// How `tsloc station` is told which protocol a found instrument speaks.
enum Selector<'a> {
    /// `--protocol NAME`.
    Protocol(&'static str),
    /// `--description FILE`.
    Description(&'a PathBuf),
}

impl Selector<'_> {
    /// The option as `tsloc station` takes it.
    fn option(&self) -> String {
        match self {
            Selector::Protocol(p) => format!("--protocol {p}"),
            Selector::Description(path) => format!("--description {}", path.display()),
        }
    }
}

/// The protocols looked for, in order: the quick answers first (GeoCOM, GSI Online, Topcon's
/// acknowledgement, the description files'), Sokkia SET last (its answer is a measurement).
/// With each, how `tsloc station` selects it.
fn protocols(args: &ProbeArgs) -> Result<Vec<(ProbeProtocol, Selector<'_>)>> {
    let mut list = vec![
        (ProbeProtocol::Geocom, Selector::Protocol("geocom")),
        (ProbeProtocol::Gsi, Selector::Protocol("gsi")),
        (
            ProbeProtocol::Described(topcon_gts()),
            Selector::Protocol("topcon"),
        ),
    ];
    for path in &args.description {
        list.push((
            ProbeProtocol::Described(read_description(path)?),
            Selector::Description(path),
        ));
    }
    list.push((
        ProbeProtocol::Described(sokkia_set(RequestFraming::BareDc1)),
        Selector::Protocol("sokkia"),
    ));
    Ok(list)
}

fn heard_text(heard: &Heard) -> String {
    match heard {
        Heard::Nothing => "nothing".into(),
        Heard::Foreign(n) => format!("{n} byte(s) of something else"),
        Heard::Answer => "an answer".into(),
        Heard::NotOpened(e) => format!("the port did not open: {e}"),
    }
}

fn attempt_json(a: &Attempt) -> serde_json::Value {
    let heard = match &a.heard {
        Heard::Nothing => json!("nothing"),
        Heard::Foreign(n) => json!({"foreign_bytes": n}),
        Heard::Answer => json!("answer"),
        Heard::NotOpened(e) => json!({"not_opened": e}),
    };
    json!({"protocol": a.protocol, "baud": a.settings.baud, "data_bits": a.settings.data_bits,
           "parity": a.settings.parity.name(), "stop_bits": a.settings.stop_bits,
           "heard": heard, "took_s": a.took.as_secs_f64()})
}

/// Runs `tsloc station probe`.
pub fn run(args: ProbeArgs) -> Result<ExitCode> {
    let list = protocols(&args)?;
    let candidates: Vec<ProbeProtocol> = list.iter().map(|(p, _)| p.clone()).collect();
    let total: usize = candidates.iter().map(|p| p.settings().len()).sum();
    let mut done = 0;
    let report = probe(&args.port, &candidates, |a| {
        done += 1;
        eprintln!(
            "[{done}/{total}] {} at {}: {} ({:.2} s)",
            a.protocol,
            a.settings,
            heard_text(&a.heard),
            a.took.as_secs_f64()
        );
    })
    .map_err(|e| fail(exit::USAGE_OR_IO, anyhow::anyhow!("{}: {e}", args.port)))?;
    let mut out = std::io::stdout().lock();
    let Some(found) = &report.found else {
        let heard: Vec<String> = report
            .attempts
            .iter()
            .filter(|a| matches!(a.heard, Heard::Foreign(_)))
            .map(|a| format!("{} at {}", a.protocol, a.settings))
            .collect();
        let hint = if heard.is_empty() {
            "nothing answered at all: is the instrument on, its interface set to the cable's port, the cable right?".to_string()
        } else {
            format!(
                "bytes came back, in no known protocol, when trying {}",
                heard.join("; ")
            )
        };
        if args.json {
            let j = json!({"ok": false, "took_s": report.took.as_secs_f64(),
                           "attempts": report.attempts.iter().map(attempt_json).collect::<Vec<_>>()});
            writeln!(out, "{j}")?;
        }
        return Err(fail(
            exit::CONTENT,
            anyhow::anyhow!(
                "{}: no known instrument found in {} attempts ({:.1} s): {hint}",
                args.port,
                report.attempts.len(),
                report.took.as_secs_f64()
            ),
        ));
    };
    let selector = list.get(found.index).map(|(_, selector)| selector);
    write_found(&mut out, &args, &report, found, selector)?;
    Ok(ExitCode::SUCCESS)
}

fn write_found(
    out: &mut impl std::io::Write,
    args: &ProbeArgs,
    report: &ProbeReport,
    found: &Found,
    selector: Option<&Selector<'_>>,
) -> Result<()> {
    let s = found.settings;
    let (protocol_arg, description_arg) = match selector {
        Some(Selector::Protocol(p)) => (Some(*p), None),
        Some(Selector::Description(path)) => (None, Some(*path)),
        None => (None, None),
    };
    let option = selector.map_or_else(String::new, Selector::option);
    let command = format!(
        "tsloc station info --port {} {option} --baud {} --data-bits {} --parity {} --stop-bits {}",
        args.port,
        s.baud,
        s.data_bits,
        s.parity.name(),
        s.stop_bits
    );
    if args.json {
        let j = json!({"ok": true, "protocol": protocol_arg.unwrap_or(&found.protocol),
                       "description": description_arg.map(|p| p.display().to_string()),
                       "baud": s.baud, "data_bits": s.data_bits, "parity": s.parity.name(),
                       "stop_bits": s.stop_bits, "instrument": found.instrument,
                       "command": command, "took_s": report.took.as_secs_f64(),
                       "attempts": report.attempts.iter().map(attempt_json).collect::<Vec<_>>()});
        writeln!(out, "{j}")?;
        return Ok(());
    }
    let name = found.instrument.as_deref().map_or(String::new(), |n| {
        format!(", the instrument says it is \"{n}\"")
    });
    writeln!(
        out,
        "found {} at {s}{name} ({} attempts, {:.1} s)",
        found.protocol,
        report.attempts.len(),
        report.took.as_secs_f64()
    )?;
    writeln!(out, "  {command}")?;
    // Only GeoCOM aims and fine-adjusts, what `tsloc localize` needs.
    if let Some(p @ "geocom") = protocol_arg {
        writeln!(
            out,
            "  site file: [station] protocol = \"{p}\", baud = {}",
            s.baud
        )?;
        if (s.data_bits, s.parity, s.stop_bits) != (8, tsloc_station::host::Parity::None, 1) {
            writeln!(
                out,
                "  (the site file's [station] opens the port 8N1: this instrument needs {}{}{})",
                s.data_bits,
                s.parity.letter(),
                s.stop_bits
            )?;
        }
    }
    Ok(())
}
