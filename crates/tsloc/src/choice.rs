//! The named choices of a site file and the command line, each defined once: serde reads and
//! writes them by the same lower-case names that clap takes (feature `clap`).

use serde::{Deserialize, Serialize};
use tsloc_solver::InstrumentModel;

/// How `tsloc localize` estimates the robot's pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LocalizeMethod {
    /// One registration from this setup (station ← base).
    #[default]
    Single,
    /// The registration, then one adjustment of the whole session so far with its tie points
    /// (see `[network]`): the robot's pose in the first setup's frame.
    Network,
}

/// How `tsloc localize` measures the robot's points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LocalizeMode {
    /// Stop and go: the arm stops at every point and the instrument measures it.
    #[default]
    Static,
    /// Continuous tracking: one point measured and locked onto, the others swept through while
    /// the instrument follows the prism and the controller streams its pose (GeoCOM with
    /// LOCK, a UR controller).
    Tracking,
}

/// An instrument preset: its data-sheet noise and the name a virtual one reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Instrument {
    /// Hilti POS 150: 5", 2 mm + 2 ppm (the paper's instrument).
    Pos150,
    /// Leica TS16 1": 1", 1 mm + 1.5 ppm.
    Ts16,
}

impl Instrument {
    /// Every preset.
    pub const ALL: [Instrument; 2] = [Instrument::Pos150, Instrument::Ts16];

    /// The preset's name in site files, problems and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Instrument::Pos150 => "pos150",
            Instrument::Ts16 => "ts16",
        }
    }

    /// The preset with this name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|i| i.name() == name)
    }

    /// The angle and distance noise of the data sheet.
    pub const fn model(self) -> InstrumentModel {
        match self {
            Instrument::Pos150 => InstrumentModel::POS150,
            Instrument::Ts16 => InstrumentModel::TS16,
        }
    }

    /// The noise of the instrument's tracking distance programme: the angles of its class, a
    /// distance of 3 mm + 1.5 ppm (tracking programmes trade accuracy for rate: a few mm + 1.5
    /// ppm on the data sheets, against the static programme's 1–2 mm).
    pub const fn tracking_model(self) -> InstrumentModel {
        tracking_of(self.model())
    }

    /// The name a virtual instrument of this kind reports (CSV_GetInstrumentName).
    pub const fn virtual_name(self) -> &'static str {
        match self {
            Instrument::Pos150 => "Virtual POS 150 5\"",
            Instrument::Ts16 => "Virtual TS16 1\"",
        }
    }
}

/// The tracking distance programme's noise of an instrument whose static noise is `model`: its
/// angles, a distance of 3 mm + 1.5 ppm (see [`Instrument::tracking_model`]).
pub const fn tracking_of(model: InstrumentModel) -> InstrumentModel {
    InstrumentModel {
        distance_sigma_constant: 0.003,
        distance_sigma_ppm: 1.5,
        ..model
    }
}

impl std::fmt::Display for Instrument {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The protocol a total station speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Leica GeoCOM ASCII (motorised, ATR: the one a localisation needs).
    Geocom,
    /// Leica GSI Online.
    Gsi,
    /// Sokkia SET.
    Sokkia,
    /// Topcon GTS (GTS-300 series).
    Topcon,
}

impl Protocol {
    /// The protocol's name in site files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Protocol::Geocom => "geocom",
            Protocol::Gsi => "gsi",
            Protocol::Sokkia => "sokkia",
            Protocol::Topcon => "topcon",
        }
    }
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A robot controller's vendor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Vendor {
    /// Universal Robots (RTDE and the primary interface).
    Ur,
    /// ABB (Robot Web Services 1.0 or 2.0, the RAPID move server, optionally EGM).
    Abb,
}

impl Vendor {
    /// The vendor's name in site files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Vendor::Ur => "ur",
            Vendor::Abb => "abb",
        }
    }
}

impl std::fmt::Display for Vendor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
