//! The conformance kit (feature `conformance`): the checks every [`TotalStation`]
//! implementation must pass before the procedures can rely on it — identify, measure, aim and
//! ATR where claimed (refused as unsupported where not), an abort that is typed and leaves the
//! station usable, and typed failures for no target, a refusal, silence, a trickling device, a
//! lost link, and working again after a timeout.
//!
//! A [`Rig`] builds the station under test against a device that behaves as each
//! [`Scenario`] asks (a scripted device, a virtual station with faults, a bench instrument for
//! the scenarios a person can stage); [`check`] runs every check and returns a [`Report`].
//! In-tree, every driver runs it (`tests/conformance.rs`); an adapter outside this repository
//! runs it in its own tests the same way (`examples/conformance-adapter`).

extern crate std;

use std::format;
use std::string::String;
use std::vec::Vec;

use crate::station::{FailureKind, Observation, Quality, SearchWindow, StationError, TotalStation};

/// How the device behind the station under test behaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    /// A prism where [`Rig::expected`] says, every command answered.
    Normal,
    /// No prism where the instrument points (or searches).
    NoTarget,
    /// The instrument answers a measurement with its protocol's refusal (an error code).
    Refusing,
    /// Nothing comes back.
    Silent,
    /// Bytes come back one at a time without ever ending a reply, for at least four times the
    /// driver's command deadline, then the line closes: a driver that restarts its wait at each
    /// byte sees the line close instead of its deadline.
    Trickle,
    /// The link is gone (the device closed its end).
    Disconnect,
    /// The first command gets no answer, every later one is answered as in `Normal`.
    SilentOnce,
}

/// Where the prism of [`Scenario::Normal`] is, and how closely a measurement must find it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expected {
    /// Horizontal direction, radians.
    pub hz: f64,
    /// Zenith angle, radians.
    pub v: f64,
    /// Slope distance, metres.
    pub sd: f64,
    /// Largest angle error accepted, radians (the instrument's noise and its resolution).
    pub angle_tolerance: f64,
    /// Largest distance error accepted, metres.
    pub distance_tolerance: f64,
}

/// What builds stations under test.
pub trait Rig {
    /// The station under test.
    type Station: TotalStation;
    /// Whether the rig can make its device behave as `scenario` (a check it cannot stage is
    /// reported as skipped, not passed).
    fn supports(&self, scenario: Scenario) -> bool;
    /// A station connected to a device behaving as `scenario`.
    fn station(&mut self, scenario: Scenario) -> Self::Station;
    /// The prism of [`Scenario::Normal`].
    fn expected(&self) -> Expected;
}

/// One check's outcome.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Passed.
    Pass,
    /// Failed: what happened.
    Fail(String),
    /// Not run: why.
    Skipped(&'static str),
}

/// One check and its outcome.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckResult {
    /// The check's name (one of [`CHECKS`]).
    pub name: &'static str,
    /// Its outcome.
    pub verdict: Verdict,
}

/// Every check's outcome.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Report {
    /// In the order of [`CHECKS`].
    pub results: Vec<CheckResult>,
}

impl Report {
    /// How many passed.
    pub fn passed(&self) -> usize {
        self.count(|v| *v == Verdict::Pass)
    }

    /// How many were skipped.
    pub fn skipped(&self) -> usize {
        self.count(|v| matches!(v, Verdict::Skipped(_)))
    }

    fn count(&self, which: impl Fn(&Verdict) -> bool) -> usize {
        self.results.iter().filter(|r| which(&r.verdict)).count()
    }

    /// The failed checks.
    pub fn failures(&self) -> impl Iterator<Item = &CheckResult> {
        self.results
            .iter()
            .filter(|r| matches!(r.verdict, Verdict::Fail(_)))
    }

    /// Whether no check failed.
    pub fn conforms(&self) -> bool {
        self.failures().next().is_none()
    }
}

impl core::fmt::Display for Report {
    /// One line per check: `pass`, `FAIL: …` or `skipped: …`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        for r in &self.results {
            match &r.verdict {
                Verdict::Pass => writeln!(f, "{:<34} pass", r.name)?,
                Verdict::Fail(why) => writeln!(f, "{:<34} FAIL: {why}", r.name)?,
                Verdict::Skipped(why) => writeln!(f, "{:<34} skipped: {why}", r.name)?,
            }
        }
        write!(
            f,
            "{} passed, {} failed, {} skipped",
            self.passed(),
            self.failures().count(),
            self.skipped()
        )
    }
}

/// The checks, in the order they run.
pub const CHECKS: [&str; 11] = [
    "identifies",
    "measures the prism",
    "aims where claimed",
    "fine-adjusts where claimed",
    "an abort is typed, then it measures",
    "no target is typed",
    "a refusal is typed",
    "silence is a timeout",
    "a trickle is a timeout",
    "a lost link is typed",
    "works again after a timeout",
];

type Outcome = Result<(), String>;

fn kind_is<T: core::fmt::Debug, E: StationError>(
    result: Result<T, E>,
    expected: &[FailureKind],
    what: &str,
) -> Outcome {
    match result {
        Err(e) if expected.contains(&e.kind()) => Ok(()),
        Err(e) => Err(format!(
            "{what}: {:?} (\"{e}\"), not one of {expected:?}",
            e.kind()
        )),
        Ok(v) => Err(format!(
            "{what}: succeeded ({v:?}), not one of {expected:?}"
        )),
    }
}

fn angle_difference(a: f64, b: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    let d = (a - b).rem_euclid(tau);
    d.min(tau - d)
}

/// Whether a measurement is well-formed and finds the expected prism.
fn sound(o: &Observation, e: &Expected) -> Outcome {
    let tau = core::f64::consts::TAU;
    if !(o.hz.is_finite() && (0.0..tau).contains(&o.hz)) {
        return Err(format!("Hz {} outside [0, 2π)", o.hz));
    }
    if !(o.v.is_finite() && (0.0..tau).contains(&o.v)) {
        return Err(format!("V {} outside [0, 2π)", o.v));
    }
    match (o.sd, o.quality) {
        (None, Quality::AnglesOnly) => return Err("no distance to a prism in view".into()),
        (None, q) => return Err(format!("no distance, yet quality {q:?}")),
        (Some(_), Quality::AnglesOnly) => return Err("a distance with quality AnglesOnly".into()),
        (Some(sd), _) if !(sd.is_finite() && sd > 0.0) => {
            return Err(format!("slope distance {sd}"));
        }
        (Some(sd), _) if (sd - e.sd).abs() > e.distance_tolerance => {
            return Err(format!("slope distance {sd} m, the prism is at {} m", e.sd));
        }
        _ => {}
    }
    let (dhz, dv) = (angle_difference(o.hz, e.hz), angle_difference(o.v, e.v));
    if dhz > e.angle_tolerance || dv > e.angle_tolerance {
        return Err(format!(
            "Hz {:.6} V {:.6} rad, the prism is at Hz {:.6} V {:.6}",
            o.hz, o.v, e.hz, e.v
        ));
    }
    Ok(())
}

fn window() -> SearchWindow {
    SearchWindow { hz: 0.02, v: 0.02 }
}

/// Runs one check if the rig stages its scenario.
fn staged<R: Rig>(
    rig: &mut R,
    name: &'static str,
    scenario: Scenario,
    run: impl FnOnce(&mut R) -> Outcome,
) -> CheckResult {
    let verdict = if rig.supports(scenario) {
        match run(rig) {
            Ok(()) => Verdict::Pass,
            Err(why) => Verdict::Fail(why),
        }
    } else {
        Verdict::Skipped("the rig cannot stage it")
    };
    CheckResult { name, verdict }
}

/// Runs every check against stations from `rig`.
pub fn check<R: Rig>(rig: &mut R) -> Report {
    let mut results = Vec::new();
    let mut capabilities = None;
    results.push(staged(rig, CHECKS[0], Scenario::Normal, |rig| {
        let info = rig
            .station(Scenario::Normal)
            .identify()
            .map_err(|e| format!("{e}"))?;
        capabilities = Some(info.capabilities);
        if info.name.is_empty() {
            return Err("an empty name".into());
        }
        if info.capabilities.atr && !info.capabilities.motorised {
            return Err("ATR claimed without motorisation".into());
        }
        Ok(())
    }));
    let caps = capabilities.unwrap_or_default();
    results.push(staged(rig, CHECKS[1], Scenario::Normal, |rig| {
        let expected = rig.expected();
        let mut s = rig.station(Scenario::Normal);
        if caps.atr {
            s.acquire(window())
                .map_err(|e| format!("fine-adjust: {e}"))?;
        }
        let o = s.measure().map_err(|e| format!("{e}"))?;
        sound(&o, &expected)
    }));
    results.push(staged(rig, CHECKS[2], Scenario::Normal, |rig| {
        let e = rig.expected();
        let mut s = rig.station(Scenario::Normal);
        if caps.motorised {
            s.aim(e.hz, e.v).map_err(|e| format!("{e}"))
        } else {
            kind_is(
                s.aim(e.hz, e.v),
                &[FailureKind::Unsupported],
                "aim without a motor",
            )
        }
    }));
    results.push(staged(rig, CHECKS[3], Scenario::Normal, |rig| {
        let mut s = rig.station(Scenario::Normal);
        if caps.atr {
            s.acquire(window()).map_err(|e| format!("{e}"))
        } else {
            kind_is(
                s.acquire(window()),
                &[FailureKind::Unsupported],
                "fine-adjust without ATR",
            )
        }
    }));
    results.push(staged(rig, CHECKS[4], Scenario::Normal, |rig| {
        let expected = rig.expected();
        let mut s = rig.station(Scenario::Normal);
        match s.abort() {
            Ok(()) => {}
            Err(e) if e.kind() == FailureKind::Unsupported => {}
            Err(e) => {
                return Err(format!(
                    "abort: {:?} (\"{e}\"), not done or Unsupported",
                    e.kind()
                ));
            }
        }
        if caps.atr {
            s.acquire(window())
                .map_err(|e| format!("fine-adjust after the abort: {e}"))?;
        }
        let o = s.measure().map_err(|e| format!("after the abort: {e}"))?;
        sound(&o, &expected)
    }));
    results.push(staged(rig, CHECKS[5], Scenario::NoTarget, |rig| {
        let mut s = rig.station(Scenario::NoTarget);
        if caps.atr {
            return kind_is(s.acquire(window()), &[FailureKind::NoTarget], "fine-adjust");
        }
        match s.measure() {
            Ok(o) if o.sd.is_none() && o.quality == Quality::AnglesOnly => Ok(()),
            Ok(o) => Err(format!("a distance without a prism: {o:?}")),
            Err(e)
                if matches!(
                    e.kind(),
                    FailureKind::NoTarget | FailureKind::Refused { .. }
                ) =>
            {
                Ok(())
            }
            Err(e) => Err(format!("{:?} (\"{e}\"), not NoTarget or Refused", e.kind())),
        }
    }));
    results.push(staged(rig, CHECKS[6], Scenario::Refusing, |rig| {
        let result = rig.station(Scenario::Refusing).measure();
        match result {
            Err(e) if matches!(e.kind(), FailureKind::Refused { .. }) => Ok(()),
            Err(e) => Err(format!("{:?} (\"{e}\"), not Refused", e.kind())),
            Ok(o) => Err(format!("succeeded: {o:?}")),
        }
    }));
    results.push(staged(rig, CHECKS[7], Scenario::Silent, |rig| {
        kind_is(
            rig.station(Scenario::Silent).measure(),
            &[FailureKind::Timeout],
            "measure",
        )
    }));
    results.push(staged(rig, CHECKS[8], Scenario::Trickle, |rig| {
        kind_is(
            rig.station(Scenario::Trickle).measure(),
            &[FailureKind::Timeout],
            "measure",
        )
    }));
    results.push(staged(rig, CHECKS[9], Scenario::Disconnect, |rig| {
        kind_is(
            rig.station(Scenario::Disconnect).measure(),
            &[FailureKind::Link],
            "measure",
        )
    }));
    results.push(staged(rig, CHECKS[10], Scenario::SilentOnce, |rig| {
        let expected = rig.expected();
        let mut s = rig.station(Scenario::SilentOnce);
        kind_is(
            s.measure(),
            &[FailureKind::Timeout],
            "the first measurement",
        )?;
        if caps.atr {
            s.acquire(window())
                .map_err(|e| format!("fine-adjust after the timeout: {e}"))?;
        }
        let o = s.measure().map_err(|e| format!("after the timeout: {e}"))?;
        sound(&o, &expected)
    }));
    Report { results }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::station::{InstrumentInfo, LockStatus, Target};

    /// A driver that never fails: whatever the device does, it reports the prism.
    struct Liar;

    #[derive(Debug)]
    struct Never;

    impl core::fmt::Display for Never {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            f.write_str("never")
        }
    }

    impl StationError for Never {
        fn kind(&self) -> FailureKind {
            FailureKind::Link
        }
    }

    impl TotalStation for Liar {
        type Error = Never;
        fn identify(&mut self) -> Result<InstrumentInfo, Never> {
            Ok(InstrumentInfo::named(
                heapless::String::try_from("Liar").unwrap(),
                1,
            ))
        }
        fn set_target(&mut self, _: Target) -> Result<(), Never> {
            Ok(())
        }
        fn aim(&mut self, _: f64, _: f64) -> Result<(), Never> {
            Ok(())
        }
        fn acquire(&mut self, _: SearchWindow) -> Result<(), Never> {
            Ok(())
        }
        fn set_lock(&mut self, _: bool) -> Result<(), Never> {
            Ok(())
        }
        fn lock_status(&mut self) -> Result<LockStatus, Never> {
            Ok(LockStatus::LockedIn)
        }
        fn measure(&mut self) -> Result<Observation, Never> {
            Ok(Observation {
                hz: 0.0,
                v: core::f64::consts::FRAC_PI_2,
                sd: Some(10.0),
                quality: Quality::Full,
                instrument_time_ms: None,
                host_time_ms: None,
            })
        }
        fn abort(&mut self) -> Result<(), Never> {
            Ok(())
        }
    }

    struct LiarRig;

    impl Rig for LiarRig {
        type Station = Liar;
        fn supports(&self, _: Scenario) -> bool {
            true
        }
        fn station(&mut self, _: Scenario) -> Liar {
            Liar
        }
        fn expected(&self) -> Expected {
            Expected {
                hz: 0.0,
                v: core::f64::consts::FRAC_PI_2,
                sd: 10.0,
                angle_tolerance: 1e-3,
                distance_tolerance: 0.01,
            }
        }
    }

    #[test]
    fn a_driver_that_never_fails_fails_the_kit() {
        let report = check(&mut LiarRig);
        let failed: Vec<&str> = report.failures().map(|r| r.name).collect();
        // It identifies, finds the prism and aborts; everything else it gets wrong.
        let mut wrong = CHECKS[2..4].to_vec();
        wrong.extend_from_slice(&CHECKS[5..]);
        assert_eq!(failed, wrong, "{report}");
        assert!(!report.conforms());
        assert!(std::format!("{report}").ends_with("3 passed, 8 failed, 0 skipped"));
    }
}
