//! `tsloc init`: a commented starter site file for the user's devices, which `tsloc localize`
//! accepts once the two addresses are filled in (until then it names them as empty).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};

/// The instrument a starter is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InitStation {
    /// Leica GeoCOM (motorised, ATR): the one a localisation needs.
    Geocom,
    /// Leica GSI Online: cannot aim, so it cannot localise (refused, with why).
    Gsi,
    /// Sokkia SET: cannot aim, so it cannot localise (refused, with why).
    Sokkia,
}

/// The robot controller a starter is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InitRobot {
    /// Universal Robots (RTDE and the primary interface).
    Ur,
    /// ABB (Robot Web Services and tsloc's RAPID move server).
    Abb,
}

/// `tsloc init`'s arguments.
#[derive(Debug, Args)]
pub struct InitArgs {
    /// The total station.
    #[arg(long, value_enum, default_value_t = InitStation::Geocom)]
    pub station: InitStation,
    /// The robot controller.
    #[arg(long, value_enum, default_value_t = InitRobot::Ur)]
    pub robot: InitRobot,
    /// Write the site file here (default: standard output).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite `--out` when it exists.
    #[arg(long, requires = "out")]
    pub force: bool,
}

/// The starter's sections that depend on nothing the user chose.
const TASK: &str = r#"
[robot.workspace]              # the arm's reach: a sphere of radius r about (0, 0, h), base frame, m;
h = 0.16                       # the planner and the safety envelope both use it
r = 0.85
z_min = 0.05                   # no point below this height

[task]
# Where the robot will work, base frame, m: the predicted error is held small there.
targets = [[1.5, 0.0, 1.0], [4.0, 1.0, 0.5]]
tolerance_mm = 5.0             # largest predicted horizontal 1σ at any target; more points are planned until it holds
point_sigma_mm = 1.0           # the prism on the arm: centring and the arm's own error, 1σ per axis
points = 6                     # points in the first round
max_points = 12
# obstacles = [{ min = [0.6, -1.0, 0.0], max = [0.8, -0.6, 2.0] }]   # boxes that block lines of sight
"#;

/// Continuous tracking, commented out: it needs the controller's pose stream (UR's RTDE, ABB's
/// EGM with `robot.egm_port`).
const TRACKING: &str = r#"
# [localize]                   # continuous tracking (or tsloc localize --tracking): one point
# mode = "tracking"            # measured and locked onto, the others swept through
# sweep_points = 4             # prism positions planned for the targets
# sweep_speed = 0.25           # m/s (robot.speed when not given)
# line_sigma_mm = 5.0          # the arm's error one straight move shares (task.point_sigma_mm)
# prism_cyclic_sigma_mm = 0.0  # a 360° prism's cyclic error, RMS, mm (0: not modelled)
# compliance_mrad_per_m = 0.0  # the base's tilt per metre of reach under the arm (0: rigid)
# angle_lag_sigma_ms = 0.0     # a tracking measurement's angles after its distance, prior 1σ
# lock_min_range_m = 5.5       # every line beyond LOCK's minimum range (5 m) and the setup's error
# sweep_time_budget_s = 15.0   # the most the sweep's lines may take in motion (none: no limit)
# max_sweeps = 2               # a failed gate sweeps again (two more waypoints), up to this many
"#;

/// The starter site file for `station` and `robot`.
pub fn starter(station: InitStation, robot: InitRobot) -> Result<String> {
    match station {
        InitStation::Geocom => {}
        InitStation::Gsi | InitStation::Sokkia => bail!(
            "--station {}: a localisation aims the instrument at each point and fine-adjusts \
             onto the prism, which {} cannot do; it needs a motorised GeoCOM instrument \
             (--station geocom). tsloc station info|measure talks to this one.",
            station
                .to_possible_value()
                .map_or("?".into(), |v| v.get_name().to_string()),
            match station {
                InitStation::Gsi => "GSI Online",
                _ => "Sokkia SET",
            }
        ),
    }
    let mut text = String::from(
        "# A starter site file (tsloc init). Fill in the two addresses — station.port and robot.host —\n\
         # and the rough setup below, then:\n\
         #   tsloc localize --config THIS_FILE\n\
         # Until the addresses are filled in, tsloc localize names them and moves nothing.\n\
         \n\
         [station]\n\
         port = \"\"                      # FILL IN: the serial device (/dev/ttyUSB0, COM3) or tcp:HOST:PORT\n\
         protocol = \"geocom\"\n\
         baud = 19200                   # the instrument's setting (GeoCOM's default 19 200 8N1)\n\
         instrument = \"ts16\"            # noise preset: ts16 (1\", 1 mm + 1.5 ppm) or pos150 (5\", 2 mm + 2 ppm)\n\
         # The instrument's rough place, for aiming only: where it stands in the robot's base frame\n\
         # (m, taped or paced), and the Hz it reads looking along the robot's +x axis.\n\
         position_in_base = [-6.0, -2.0, 1.5]\n\
         base_x_hz_deg = 75.0\n\
         search_window_deg = 10.0       # ATR search half-width until three points are in\n\
         \n\
         [robot]\n",
    );
    text += match robot {
        InitRobot::Ur => {
            "vendor = \"ur\"\n\
             host = \"\"                      # FILL IN: the controller's address (192.168.0.10)\n\
             rtde_port = 30004\n\
             primary_port = 30001\n"
        }
        InitRobot::Abb => {
            "vendor = \"abb\"\n\
             host = \"\"                      # FILL IN: the RWS URL: http://HOST (RobotWare 6) or https://HOST (RobotWare 7)\n\
             # user = \"Default User\"        # the RWS user and its password (RobotWare's defaults)\n\
             # password = \"robotics\"\n\
             # fingerprint = \"AB:CD:…\"      # RobotWare 7 (https): required, the SHA-256 fingerprint of the controller's certificate\n\
             # egm_port = 6510              # EGM feedback on this UDP port: settles moves, and tracking needs it\n"
        }
    };
    text += "speed = 0.25                   # TCP speed between points, m/s\n\
             acceleration = 1.2             # m/s²\n\
             max_speed = 0.25               # the safety envelope's limits: a move above them is refused\n\
             max_acceleration = 1.2\n\
             tool_orientation = [0.0, 0.0, 1.0, 0.0]   # the tool at every point: unit quaternion w, x, y, z (pointing down)\n";
    text += TASK;
    text += TRACKING;
    Ok(text)
}

/// Runs `tsloc init`.
pub fn execute(args: InitArgs) -> Result<ExitCode> {
    let text = starter(args.station, args.robot)?;
    match &args.out {
        None => std::io::stdout().lock().write_all(text.as_bytes())?,
        Some(path) => {
            let mut options = std::fs::OpenOptions::new();
            options.write(true);
            if args.force {
                options.create(true).truncate(true);
            } else {
                options.create_new(true);
            }
            let mut file = options.open(path).with_context(|| {
                if path.exists() && !args.force {
                    format!("{} exists (--force overwrites it)", path.display())
                } else {
                    path.display().to_string()
                }
            })?;
            file.write_all(text.as_bytes())
                .and_then(|()| file.sync_all())
                .with_context(|| path.display().to_string())?;
            eprintln!(
                "wrote {}: fill in station.port and robot.host, then tsloc localize --config {}",
                path.display(),
                path.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tsloc::site::SessionConfig;

    fn filled(text: &str, host: &str) -> String {
        text.replacen("port = \"\"", "port = \"/dev/ttyUSB0\"", 1)
            .replacen("host = \"\"", &format!("host = \"{host}\""), 1)
    }

    #[test]
    fn the_starters_are_accepted_once_the_addresses_are_filled_in() {
        for (robot, host) in [
            (InitRobot::Ur, "192.168.0.10"),
            (InitRobot::Abb, "http://192.168.125.1"),
        ] {
            let text = starter(InitStation::Geocom, robot).expect("a starter");
            let unfilled = SessionConfig::from_toml(&text).expect_err("the addresses are empty");
            assert_eq!(unfilled.key, "station.port", "{unfilled}");
            let only_port = text.replacen("port = \"\"", "port = \"/dev/ttyUSB0\"", 1);
            let no_host = SessionConfig::from_toml(&only_port).expect_err("the host is empty");
            assert_eq!(no_host.key, "robot.host", "{no_host}");
            let config = SessionConfig::from_toml(&filled(&text, host))
                .unwrap_or_else(|e| panic!("{robot:?}: {e}"));
            assert_eq!(config.station.port, "/dev/ttyUSB0");
            assert_eq!(config.robot.host, host);
            assert!(!config.tracking());
        }
    }

    #[test]
    fn the_starters_tracking_sections_are_accepted_once_uncommented() {
        let text = starter(InitStation::Geocom, InitRobot::Ur).expect("a starter");
        let uncommented = with_tracking_uncommented(&text);
        let config = SessionConfig::from_toml(&filled(&uncommented, "192.168.0.10"))
            .unwrap_or_else(|e| panic!("{e}\n{uncommented}"));
        assert!(config.tracking());
        let l = config.localize.expect("[localize]");
        assert_eq!((l.sweep_points, l.sweep_speed), (4, Some(0.25)));
        // The ABB starter's is accepted with EGM (its pose stream), refused with why without.
        let abb = starter(InitStation::Geocom, InitRobot::Abb).expect("a starter");
        let uncommented = with_tracking_uncommented(&abb);
        let no_egm = SessionConfig::from_toml(&filled(&uncommented, "http://192.168.125.1"))
            .expect_err("tracking without EGM");
        assert_eq!(no_egm.key, "localize.mode", "{no_egm}");
        assert!(no_egm.message.contains("robot.egm_port"), "{no_egm}");
        let with_egm = uncommented.replacen("# egm_port = 6510", "egm_port = 6510", 1);
        let config = SessionConfig::from_toml(&filled(&with_egm, "http://192.168.125.1"))
            .unwrap_or_else(|e| panic!("{e}\n{with_egm}"));
        assert!(config.tracking());
        assert_eq!(config.robot.egm_port, Some(6510));
    }

    /// `text` with the commented `[localize]` block's lines uncommented.
    fn with_tracking_uncommented(text: &str) -> String {
        text.lines()
            .map(|l| match l.strip_prefix("# ") {
                Some(rest) if is_tracking_line(rest) => rest.to_string(),
                _ => l.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// A line of the commented `[localize]` block.
    fn is_tracking_line(line: &str) -> bool {
        TRACKING.lines().any(|t| t.strip_prefix("# ") == Some(line))
    }

    #[test]
    fn an_instrument_that_cannot_aim_is_refused_with_why() {
        for station in [InitStation::Gsi, InitStation::Sokkia] {
            let e = starter(station, InitRobot::Ur).expect_err("cannot localise");
            assert!(e.to_string().contains("--station geocom"), "{e}");
        }
    }
}
