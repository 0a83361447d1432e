//! The `tsloc solve` input format: one registration problem as JSON, parsed into solver types
//! with errors that name the field and the point.

use serde::Deserialize;
use serde_json::Value;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{
    InstrumentModel, Method, NoiseModel, PointPair, PolarObservation, SolverConfig, StationPoint,
};

/// Why a problem could not be read or solved: a stable `kind`, a message for people, and where:
/// the field's path and the point's index when the error is about one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProblemError {
    /// `invalid-input`, `degenerate`, `capacity`, `numerical` or `plan`.
    pub kind: &'static str,
    /// What was wrong, and where.
    pub message: String,
    /// The input field's path (`points[2].polar.sd`, `instrument`), when known.
    pub field: Option<String>,
    /// The index of the input point, when the error is about one.
    pub point: Option<usize>,
}

impl ProblemError {
    /// An error of `kind` without a location.
    pub fn new(kind: &'static str, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
            field: None,
            point: None,
        }
    }

    /// An `invalid-input` error.
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::new("invalid-input", message)
    }

    /// An `invalid-input` error in the field at `path` (the message is prefixed with it); a
    /// path into `points[i]` also names point `i`.
    pub fn in_field(path: &str, message: impl std::fmt::Display) -> Self {
        let point = path
            .strip_prefix("points[")
            .and_then(|rest| rest.split(']').next())
            .and_then(|i| i.parse().ok());
        Self {
            field: Some(path.to_string()),
            point,
            ..Self::invalid(format!("{path}: {message}"))
        }
    }
}

impl std::fmt::Display for ProblemError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.kind, self.message)
    }
}

impl std::error::Error for ProblemError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PolarInput {
    hz: f64,
    v: f64,
    sd: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PointInput {
    robot: [f64; 3],
    polar: Option<PolarInput>,
    station: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InstrumentInput {
    angle_sigma_arcsec: f64,
    distance_sigma_mm: f64,
    distance_sigma_ppm: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProblemInput {
    instrument: Value,
    point_sigma_mm: Option<f64>,
    method: Option<String>,
    points: Vec<PointInput>,
    targets: Option<Vec<[f64; 3]>>,
    alpha_global: Option<f64>,
    alpha_local: Option<f64>,
    reject_blunders: Option<bool>,
}

/// Most targets a problem may map into the station frame.
pub const MAX_TARGETS: usize = 1024;

/// A parsed registration problem, ready for the solver.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The estimator to run.
    pub method: Method,
    /// Solver settings, including the noise model.
    pub config: SolverConfig,
    /// The point pairs, in input order.
    pub points: Vec<PointPair>,
    /// Robot-frame targets to map into the station frame.
    pub targets: Vec<Vector3<f64>>,
}

/// Walks one JSON value and fails on the first object that repeats a key, at any depth; the
/// error names the key's path (`points[2].robot`). serde_json keeps the last of duplicate keys
/// silently, so a problem could otherwise be read differently than it was written.
struct UniqueKeys {
    path: String,
}

impl<'de> serde::de::DeserializeSeed<'de> for UniqueKeys {
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> serde::de::Visitor<'de> for UniqueKeys {
    type Value = ();
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "a JSON value")
    }
    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }
    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }
    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }
    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }
    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let mut i = 0;
        while seq
            .next_element_seed(UniqueKeys {
                path: format!("{}[{i}]", self.path),
            })?
            .is_some()
        {
            i += 1;
        }
        Ok(())
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut seen = std::collections::HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            let path = if self.path.is_empty() {
                key.clone()
            } else {
                format!("{}.{key}", self.path)
            };
            if !seen.insert(key) {
                return Err(serde::de::Error::custom(format!("{path}: duplicate key")));
            }
            map.next_value_seed(UniqueKeys { path })?;
        }
        Ok(())
    }
}

/// Fails when any object in the JSON `bytes` repeats a key, naming its path.
pub fn reject_duplicate_keys(bytes: &[u8]) -> Result<(), ProblemError> {
    use serde::de::DeserializeSeed as _;
    let mut de = serde_json::Deserializer::from_slice(bytes);
    UniqueKeys {
        path: String::new(),
    }
    .deserialize(&mut de)
    .map_err(|e| ProblemError::invalid(e.to_string()))
}

/// Reads JSON bytes into `T`; errors name the path of the bad field, and a key repeated at any
/// level is refused.
pub fn parse_json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, ProblemError> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if path == "." || path.is_empty() {
            ProblemError::invalid(inner.to_string())
        } else {
            ProblemError::in_field(&path, inner)
        }
    })?;
    de.end()
        .map_err(|e| ProblemError::invalid(format!("after the value: {e}")))?;
    reject_duplicate_keys(bytes)?;
    Ok(value)
}

/// An instrument given as a preset name or a data-sheet object.
pub fn parse_instrument(value: Value) -> Result<InstrumentModel, ProblemError> {
    match value {
        Value::String(name) => crate::choice::Instrument::from_name(&name)
            .map(crate::choice::Instrument::model)
            .ok_or_else(|| {
                ProblemError::in_field(
                    "instrument",
                    format!("unknown preset {name:?} (expected \"pos150\" or \"ts16\")"),
                )
            }),
        other @ Value::Object(_) => {
            let i: InstrumentInput = serde_path_to_error::deserialize(other).map_err(|e| {
                let path = format!("instrument.{}", e.path());
                ProblemError::in_field(&path, e.into_inner())
            })?;
            Ok(InstrumentModel::from_datasheet(
                i.angle_sigma_arcsec,
                i.distance_sigma_mm,
                i.distance_sigma_ppm,
            ))
        }
        _ => Err(ProblemError::in_field(
            "instrument",
            "expected a preset name or {angle_sigma_arcsec, distance_sigma_mm, distance_sigma_ppm}",
        )),
    }
}

impl Problem {
    /// Parses one problem from JSON bytes.
    pub fn from_json(bytes: &[u8]) -> Result<Self, ProblemError> {
        Self::from_input(parse_json(bytes)?)
    }

    fn from_input(input: ProblemInput) -> Result<Self, ProblemError> {
        let method = match input.method.as_deref() {
            None => Method::Ml,
            Some(name) => Method::from_name(name).ok_or_else(|| {
                let known: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
                ProblemError::in_field(
                    "method",
                    format!("unknown {name:?} (expected one of {})", known.join(", ")),
                )
            })?,
        };
        let point_sigma_mm = input.point_sigma_mm.unwrap_or(0.0);
        let mut config = SolverConfig::new(NoiseModel::new(
            parse_instrument(input.instrument)?,
            point_sigma_mm * 1e-3,
        ));
        if let Some(a) = input.alpha_global {
            config.alpha_global = a;
        }
        if let Some(a) = input.alpha_local {
            config.alpha_local = a;
        }
        if let Some(r) = input.reject_blunders {
            config.reject_blunders = r;
        }
        let points = input
            .points
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                let station = match (p.polar, p.station) {
                    (Some(polar), None) => {
                        StationPoint::Polar(PolarObservation::new(polar.hz, polar.v, polar.sd))
                    }
                    (None, Some(s)) => StationPoint::Cartesian(Vector3::from(s)),
                    (Some(_), Some(_)) => {
                        return Err(ProblemError::in_field(
                            &format!("points[{i}]"),
                            "give either polar or station, not both",
                        ));
                    }
                    (None, None) => {
                        return Err(ProblemError::in_field(
                            &format!("points[{i}]"),
                            "missing polar or station",
                        ));
                    }
                };
                Ok(PointPair {
                    robot: Vector3::from(p.robot),
                    station,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let targets = input
            .targets
            .unwrap_or_default()
            .into_iter()
            .map(Vector3::from)
            .collect::<Vec<_>>();
        if targets.len() > MAX_TARGETS {
            return Err(ProblemError {
                field: Some("targets".into()),
                ..ProblemError::new(
                    "capacity",
                    format!(
                        "targets: {} targets, a problem takes at most {MAX_TARGETS}",
                        targets.len()
                    ),
                )
            });
        }
        if let Some(i) = targets
            .iter()
            .position(|t| !t.iter().all(|x| x.is_finite()))
        {
            return Err(ProblemError::in_field(
                &format!("targets[{i}]"),
                "not finite",
            ));
        }
        Ok(Self {
            method,
            config,
            points,
            targets,
        })
    }
}
