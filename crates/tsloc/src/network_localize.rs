//! `tsloc localize` with `task.method = "network"`: one run of a network session. The run
//! localises the robot at its stop from its setup as a single run does (journalled the same
//! way, with the points of an earlier run at the same stop measured first, so that their arm
//! configurations are shared); at a setup that has not measured the ties yet it measures them;
//! then it adjusts the whole session — the earlier runs' journals and this one — and reports
//! every stop in the first setup's frame. Every journal holds its run's measurements, so the
//! session can be adjusted again from its journals alone.

use std::path::PathBuf;

use tsloc_robot::controller::RobotController;
use tsloc_solver::nalgebra::{Matrix3, Rotation3, Vector3};
use tsloc_solver::{Base, PolarObservation, Pose, PoseWithCovariance, Site, Station};
use tsloc_station::TotalStation;

use crate::error::SessionError;
use crate::journal::{self, JournalRecord, SessionRecord};
use crate::network::{
    NetworkSession, SessionEstimate, TieAim, TieSpec, measure_ties, robot_points_config,
};
use crate::procedures::{Localization, Measured, Record};
use crate::report::{Chi2Report, NetworkReport, PoseReport, TargetReport, TieReport, pose_report};
use crate::session::{JournalSink, OpenedJournal, SessionControl, localize_with_journal, stopped};
use crate::site::{NetworkSection, SessionConfig, SiteError, SiteErrorKind};

/// An earlier run of the session, from its journal.
#[derive(Debug, Clone)]
pub struct PreviousRun {
    /// Its journal.
    pub path: PathBuf,
    /// Its setup and stop.
    pub setup: usize,
    /// Its stop.
    pub stop: usize,
    /// The robot points it measured.
    pub measured: Vec<Measured>,
    /// The tie sightings it made: tie, Hz, V, slope distance.
    pub ties: Vec<(usize, PolarObservation)>,
    /// Its registration, station ← base.
    pub registration: Pose<Base, Station>,
}

/// The registration a run's report states.
fn registration_of(report: &PoseReport) -> Pose<Base, Station> {
    let [roll, pitch, yaw] = report.rotation_rpy_rad;
    let [x, y, z] = report.translation_m;
    Pose::new(
        Rotation3::from_euler_angles(roll, pitch, yaw),
        Vector3::new(x, y, z),
    )
}

/// Reads the earlier runs' journals: each must be a finished network run.
pub fn read_previous(paths: &[PathBuf]) -> Result<Vec<PreviousRun>, SiteError> {
    paths
        .iter()
        .map(|path| {
            let name = path.display();
            let unusable =
                |why: String| SiteError::new(SiteErrorKind::EarlierRun, "network.previous", why);
            let contents = journal::read(path).map_err(|e| unusable(format!("{name}: {e}")))?;
            let config = journal::last_config(&contents.entries)
                .ok_or_else(|| unusable(format!("{name}: no session record with a site file")))?;
            let network = config
                .network
                .as_ref()
                .ok_or_else(|| unusable(format!("{name}: not a run of a network session")))?;
            let report = contents
                .entries
                .iter()
                .rev()
                .find_map(|e| match &e.record {
                    JournalRecord::Session(s) => match s.as_ref() {
                        SessionRecord::Result { report } => Some(report),
                        _ => None,
                    },
                    JournalRecord::Procedure(_) => None,
                })
                .ok_or_else(|| {
                    unusable(format!(
                        "{name}: the run has no result (finish it with --resume first)"
                    ))
                })?;
            let ties = contents
                .entries
                .iter()
                .filter_map(|e| match &e.record {
                    JournalRecord::Procedure(Record::Tie {
                        tie, observation, ..
                    }) => {
                        let [hz, v, sd] = *observation;
                        Some((*tie, PolarObservation::new(hz, v, sd)))
                    }
                    _ => None,
                })
                .collect();
            Ok(PreviousRun {
                path: path.clone(),
                setup: network.setup,
                stop: network.stop,
                measured: journal::measured_points(&contents.entries),
                ties,
                registration: registration_of(&report.pose_station_from_base),
            })
        })
        .collect()
}

/// Adds one run to the session: its setup or its stop is new (the first run adds stop 0 to
/// the datum), then its points and tie sightings.
fn add_run(
    session: &mut NetworkSession,
    setup: usize,
    stop: usize,
    registration: &Pose<Base, Station>,
    measured: &[Measured],
    ties: &[(usize, PolarObservation)],
) -> Result<(), SiteError> {
    let (setups, stops) = (session.setups(), session.stops());
    let inconsistent =
        |why: String| SiteError::new(SiteErrorKind::Inconsistent, "network.setup", why);
    if setup > setups || stop > stops || (setup == setups && stop == stops) {
        return Err(inconsistent(format!(
            "setup {setup}, stop {stop}: a run must keep the setup or the stop of an earlier one (the session has setups 0..{setups} and stops 0..{stops} so far)"
        )));
    }
    if stop == stops {
        let at = session
            .setup_pose(setup)
            .ok_or_else(|| inconsistent("no setup".into()))?;
        session.add_stop(&at.compose(registration));
    } else if setup == setups {
        let at = session
            .stop_pose(stop)
            .ok_or_else(|| inconsistent("no stop".into()))?;
        session.add_setup(&at.compose(&registration.inverse()));
    }
    session.add_robot_points(setup, stop, measured);
    for (tie, polar) in ties {
        session.add_tie(setup, *tie, *polar);
    }
    Ok(())
}

/// What a network run found.
#[derive(Debug, Clone)]
pub struct NetworkRun {
    /// The run's own registration and its gate.
    pub localization: Localization,
    /// The session's adjustment, as printed and journalled.
    pub report: NetworkReport,
    /// This stop's pose in setup 0's frame with its full covariance.
    pub stop: PoseWithCovariance<Base, Site>,
    /// This run's setup in setup 0's frame.
    pub setup: Pose<Station, Site>,
}

/// One run of a network session: localise (journalled), measure the ties from a setup that
/// has not, adjust the session, append the network's report to the journal.
pub fn run_network<S: TotalStation + Send, R: RobotController>(
    config: &SessionConfig,
    station: &mut S,
    robot: &mut R,
    opened: &mut OpenedJournal,
    control: &mut SessionControl<'_>,
) -> Result<NetworkRun, SessionError> {
    let section = config.network.as_ref().ok_or_else(|| {
        SessionError::Config(SiteError::new(
            SiteErrorKind::Inconsistent,
            "network",
            "task.method = \"network\" needs [network]",
        ))
    })?;
    let previous = read_previous(&section.previous).map_err(SessionError::Config)?;
    let first_ok = previous
        .first()
        .map_or(section.setup == 0 && section.stop == 0, |r| {
            r.setup == 0 && r.stop == 0
        });
    if !first_ok {
        return Err(SessionError::Config(SiteError::new(
            SiteErrorKind::Inconsistent,
            "network",
            "network: the session's first run is setup 0, stop 0",
        )));
    }
    // The points of the last earlier run at this stop are measured first: their arm
    // configurations are the same as then.
    let mut settings = config.localize_settings();
    settings.reuse_points = previous
        .iter()
        .rev()
        .find(|r| r.stop == section.stop)
        .map(|r| {
            r.measured
                .iter()
                .map(|m| Vector3::from(m.commanded))
                .collect()
        })
        .unwrap_or_default();
    let l = localize_with_journal(config, &settings, station, robot, opened, control)?;
    let registration = l.registration.pose.pose;

    // The session: datum setup 0 (its frame is the session's), the ties where run 0's
    // registration puts their rough positions.
    let run0 = previous.first().map_or(registration, |r| r.registration);
    let ties: Vec<TieSpec> = section
        .ties
        .iter()
        .map(|t| TieSpec {
            rough: run0.transform_point(&Vector3::from(t.position_in_base)),
            kind: t.kind,
        })
        .collect();
    let prism = section.prism_sigma_mm * 1e-3;
    let network_config = robot_points_config(
        config.station.instrument.model(),
        config.task.point_sigma_mm * 1e-3,
        prism,
    );
    let datum = PoseWithCovariance::<Station, Site>::new(Pose::identity(), Default::default());
    let mut session = NetworkSession::new(&datum, &ties, prism, network_config);
    for r in &previous {
        add_run(
            &mut session,
            r.setup,
            r.stop,
            &r.registration,
            &r.measured,
            &r.ties,
        )
        .map_err(|e| {
            // An earlier run that does not fit the session is that run's problem.
            SessionError::Config(SiteError::new(
                SiteErrorKind::EarlierRun,
                "network.previous",
                format!("{}: {}", r.path.display(), e.message),
            ))
        })?;
    }
    add_run(
        &mut session,
        section.setup,
        section.stop,
        &registration,
        &l.measured,
        &[],
    )
    .map_err(SessionError::Config)?;

    let mut warnings = Vec::new();
    let measured_here = previous
        .iter()
        .any(|r| r.setup == section.setup && !r.ties.is_empty());
    if !measured_here && !ties.is_empty() {
        // Aim from the session adjusted so far.
        let _ = session.adjust();
        let here: Vec<usize> = section
            .measure_ties
            .clone()
            .unwrap_or_else(|| (0..ties.len()).collect());
        let aim = TieAim {
            window: 2f64.to_radians(),
            distance_gate: 0.3,
        };
        let missed = {
            let mut sink = JournalSink {
                journal: &mut opened.journal,
                control,
            };
            measure_ties(station, &mut session, section.setup, &here, &aim, &mut sink)
        };
        let missed = match missed {
            Ok(missed) => missed,
            Err(e) => return Err(stopped(&mut opened.journal, station, robot, e)),
        };
        for m in &missed {
            warnings.push(format!(
                "setup {}: tie {} not measured ({}); this setup leans on the robot's points alone for it",
                m.setup, m.tie, m.reason
            ));
        }
    }
    let report = network_report(config, section, &mut session, warnings);
    let stop = stop_estimate(&session, section.stop);
    let setup = session
        .setup_pose(section.setup)
        .unwrap_or_else(Pose::identity);
    opened
        .journal
        .append(&SessionRecord::NetworkResult {
            report: report.clone(),
        })
        .map_err(SessionError::Journal)?;
    Ok(NetworkRun {
        localization: l,
        report,
        stop,
        setup,
    })
}

/// Stop `k` from the last adjustment with its covariance, or its approximation (the chain)
/// without one when the adjustment failed.
fn stop_estimate(session: &NetworkSession, k: usize) -> PoseWithCovariance<Base, Site> {
    session.stop_in_site(k).unwrap_or_else(|| {
        PoseWithCovariance::new(
            session.stop_pose(k).unwrap_or_else(Pose::identity),
            Default::default(),
        )
    })
}

/// Adjusts the session and states the result for this run's stop.
fn network_report(
    config: &SessionConfig,
    section: &NetworkSection,
    session: &mut NetworkSession,
    mut warnings: Vec<String>,
) -> NetworkReport {
    let (fit, rejected) = match session.adjust() {
        SessionEstimate::Network(a) => (
            a.fit,
            a.residuals
                .iter()
                .enumerate()
                .filter(|(_, r)| r.rejected)
                .map(|(i, _)| i)
                .collect(),
        ),
        SessionEstimate::Chain(e) => {
            warnings.push(format!(
                "the network adjustment failed ({e}); this stop is on the chain of the runs' registrations"
            ));
            (
                tsloc_solver::Fit {
                    chi2: f64::NAN,
                    dof: 0,
                    p_value: 0.0,
                    passed: false,
                },
                Vec::new(),
            )
        }
    };
    let here = stop_estimate(session, section.stop);
    let targets = config
        .task
        .targets
        .iter()
        .map(|t| {
            let (_, c) = here.transform_point(&Vector3::from(*t));
            TargetReport {
                base_m: *t,
                horizontal_sigma_mm: tsloc_solver::horizontal_sigma(&c) * 1e3,
            }
        })
        .collect();
    let ties = session
        .latest()
        .map(|a| {
            a.ties
                .iter()
                .enumerate()
                .filter(|(_, (_, c))| *c != Matrix3::zeros())
                .map(|(tie, (x, c))| TieReport {
                    tie,
                    site_m: [x.x, x.y, x.z],
                    sigma_mm: [0, 1, 2].map(|i| c[(i, i)].max(0.0).sqrt() * 1e3),
                })
                .collect()
        })
        .unwrap_or_default();
    NetworkReport {
        setup: section.setup,
        stop: section.stop,
        pose_site_from_base: pose_report(&here),
        targets,
        stops: (0..session.stops())
            .map(|k| pose_report(&stop_estimate(session, k)))
            .collect(),
        ties,
        observations: session.network().observations.len(),
        rejected,
        chi2: Chi2Report::from(&fit),
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reported_pose_reads_back_as_the_same_registration() {
        let pose = Pose::<Base, Station>::new(
            Rotation3::from_euler_angles(0.01, -0.02, 2.5),
            Vector3::new(-5.6, 1.2, -0.3),
        );
        let report = pose_report(&PoseWithCovariance::new(pose, Default::default()));
        let back = registration_of(&report);
        assert!((back.translation() - pose.translation()).norm() < 1e-12);
        assert!(back.rotation().angle_to(pose.rotation()) < 1e-12);
    }
}
