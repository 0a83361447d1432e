//! Site plans as SVG: what a surveyor looks at before the numbers — the station, the robot's
//! base with its 2σ error ellipse and heading uncertainty, the prism points (planned, measured,
//! missed, rejected) with their lines of sight, the obstacles, the task's targets with their
//! predicted 2σ ellipses, a tracking sweep's path, the arm's reach. Millimetres do not show at
//! site scale: every ellipse (and the heading's wedge) is drawn enlarged by one stated factor,
//! beside a scale bar in metres.

use std::fmt::Write as _;

use tsloc::plan_file::PlanOutcome;
use tsloc_solver::nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use tsloc_solver::plan::Aabb;
use tsloc_solver::{Base, Pose, PoseWithCovariance, Station};

/// What a prism point is in a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointKind {
    /// Chosen by the planner, not measured (yet).
    Planned,
    /// Measured and used.
    Measured,
    /// Not measured: the prism was not found or the arm did not get there.
    Missed,
    /// Measured, left out by the blunder tests.
    Rejected,
}

/// A prism point, in the plan's frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMark {
    /// Where, plan frame, m.
    pub at: Vector2<f64>,
    /// What became of it.
    pub kind: PointKind,
}

/// The robot's base: where, which way its x axis points, and how sure the estimate is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseMark {
    /// The base frame's origin, plan frame, m.
    pub at: Vector2<f64>,
    /// The direction of the base's x axis, rad from the plan's x axis (counter-clockwise).
    pub heading: f64,
    /// Horizontal covariance of the origin, m² (none for a plan, where the base is the datum).
    pub covariance: Option<Matrix2<f64>>,
    /// 1σ of the heading, rad.
    pub heading_sigma: Option<f64>,
}

/// A task target with its predicted horizontal covariance (m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetMark {
    /// Where, plan frame, m.
    pub at: Vector2<f64>,
    /// Its predicted horizontal covariance, m².
    pub covariance: Matrix2<f64>,
}

/// Everything a site plan draws, in one horizontal frame (metres, y to the left of x).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SitePlan {
    /// The picture's title.
    pub title: String,
    /// The frame's name for the axes' label ("base frame", "station frame").
    pub frame: String,
    /// The instrument.
    pub station: Vector2<f64>,
    /// The robot's base.
    pub base: Option<BaseMark>,
    /// The arm's reach: the horizontal circle its workspace sphere covers (centre, radius).
    pub reach: Option<(Vector2<f64>, f64)>,
    /// Obstacles' footprints, each a polygon.
    pub obstacles: Vec<Vec<Vector2<f64>>>,
    /// The prism points; each has its line of sight from the station unless missed.
    pub points: Vec<PointMark>,
    /// The task's targets.
    pub targets: Vec<TargetMark>,
    /// A tracking sweep's path through its waypoints.
    pub sweep: Vec<Vector2<f64>>,
    /// A network session's earlier stops of the robot, adjusted.
    pub earlier_stops: Vec<BaseMark>,
    /// A network session's tie points, adjusted, with their horizontal covariance.
    pub ties: Vec<TargetMark>,
    /// Lines printed under the legend (e.g. the gate's verdict).
    pub notes: Vec<String>,
}

/// Colours, each used for one kind of thing only (tests find things by them).
pub(crate) const BASE_COLOUR: [u8; 3] = [0xd6, 0x27, 0x28];
pub(crate) const TARGET_COLOUR: [u8; 3] = [0xff, 0x7f, 0x0e];
pub(crate) const MEASURED_COLOUR: [u8; 3] = [0x1f, 0x77, 0xb4];
pub(crate) const STATION_COLOUR: [u8; 3] = [0x2c, 0xa0, 0x2c];
const PLANNED_COLOUR: [u8; 3] = [0x9e, 0xc8, 0xe6];
const MISSED_COLOUR: [u8; 3] = [0x7f, 0x7f, 0x7f];
const REJECTED_COLOUR: [u8; 3] = [0x94, 0x67, 0xbd];
const SWEEP_COLOUR: [u8; 3] = [0x17, 0xbe, 0xcf];
pub(crate) const EARLIER_COLOUR: [u8; 3] = [0x8c, 0x56, 0x4b];
pub(crate) const TIE_COLOUR: [u8; 3] = [0xe3, 0x77, 0xc2];

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// The picture's width and the drawing's margins, pixels; the legend's band below it.
pub(crate) const WIDTH: f64 = 800.0;
const MARGIN: f64 = 40.0;
const TITLE: f64 = 36.0;
/// The legend's band: the scale bar, two rows of keys, the key's two lines and the notes.
fn legend_height(notes: usize) -> f64 {
    70.0 + 15.0 * (2 + notes) as f64 + 10.0
}

/// How the plan's frame lands on the picture: metres to pixels, and the ellipses' enlargement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct View {
    /// The plan frame's lower-left corner shown, m.
    min: Vector2<f64>,
    /// Pixels per metre.
    pub(crate) scale: f64,
    /// The drawing's height, pixels.
    height: f64,
    /// The legend's band's height, pixels.
    legend: f64,
    /// How many times an ellipse is drawn larger than it is.
    pub(crate) enlargement: f64,
}

/// 1, 2 or 5 × 10ᵏ, the nearest at or below `x` (> 0).
fn nice_below(x: f64) -> f64 {
    let magnitude = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|v| *v <= x * (1.0 + 1e-12))
        .unwrap_or(magnitude)
}

/// The semi-axes (largest first) and the angle of the first (rad from x) of the 2σ ellipse of
/// covariance `c`; `None` when it is not a covariance.
pub(crate) fn two_sigma_axes(c: &Matrix2<f64>) -> Option<(f64, f64, f64)> {
    let (a, b, d) = (c[(0, 0)], 0.5 * (c[(0, 1)] + c[(1, 0)]), c[(1, 1)]);
    if !(a.is_finite() && b.is_finite() && d.is_finite()) {
        return None;
    }
    let mean = 0.5 * (a + d);
    let radius = (0.25 * (a - d).powi(2) + b * b).sqrt();
    let (large, small) = (mean + radius, (mean - radius).max(0.0));
    if !(large > 0.0) {
        return None;
    }
    let angle = 0.5 * (2.0 * b).atan2(a - d);
    Some((2.0 * large.sqrt(), 2.0 * small.sqrt(), angle))
}

impl View {
    /// A view of everything in `plan`, 10 % padding around it, the ellipses enlarged so that
    /// the largest's semi-axis is 2–5 % of the drawing's width (a round factor).
    pub(crate) fn of(plan: &SitePlan) -> Self {
        let mut all: Vec<Vector2<f64>> = vec![plan.station];
        all.extend(plan.base.map(|b| b.at));
        all.extend(plan.earlier_stops.iter().map(|b| b.at));
        all.extend(plan.ties.iter().map(|t| t.at));
        all.extend(plan.points.iter().map(|p| p.at));
        all.extend(plan.targets.iter().map(|t| t.at));
        all.extend(plan.obstacles.iter().flatten().copied());
        all.extend(plan.sweep.iter().copied());
        if let Some((c, r)) = plan.reach {
            all.extend([c - Vector2::new(r, r), c + Vector2::new(r, r)]);
        }
        let finite: Vec<&Vector2<f64>> = all
            .iter()
            .filter(|p| p.x.is_finite() && p.y.is_finite())
            .collect();
        let fold = |f: fn(f64, f64) -> f64, start: f64, axis: usize| {
            finite.iter().map(|p| p[axis]).fold(start, f)
        };
        let (lo, hi) = (
            Vector2::new(
                fold(f64::min, f64::INFINITY, 0),
                fold(f64::min, f64::INFINITY, 1),
            ),
            Vector2::new(
                fold(f64::max, f64::NEG_INFINITY, 0),
                fold(f64::max, f64::NEG_INFINITY, 1),
            ),
        );
        let (lo, hi) = if lo.x.is_finite() {
            (lo, hi)
        } else {
            (Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0))
        };
        let span = (hi - lo).map(|v| v.max(1.0));
        let pad = span * 0.1;
        let min = lo - pad;
        let extent = span + 2.0 * pad;
        let width = WIDTH - 2.0 * MARGIN;
        // Tall sites get a tall picture, up to square.
        let scale = (width / extent.x).min(width / extent.y);
        let height = extent.y * scale;
        let largest = plan
            .targets
            .iter()
            .chain(&plan.ties)
            .map(|t| t.covariance)
            .chain(
                plan.base
                    .iter()
                    .chain(&plan.earlier_stops)
                    .filter_map(|b| b.covariance),
            )
            .filter_map(|c| two_sigma_axes(&c))
            .map(|(a, _, _)| a)
            .fold(0.0, f64::max);
        let enlargement = if largest > 0.0 {
            nice_below(0.05 * width / (largest * scale)).max(1.0)
        } else {
            1.0
        };
        Self {
            min,
            scale,
            height,
            legend: legend_height(plan.notes.len()),
            enlargement,
        }
    }

    /// The pixel of plan point `p` (y up in the plan, down in the picture).
    pub(crate) fn px(&self, p: &Vector2<f64>) -> (f64, f64) {
        (
            MARGIN + (p.x - self.min.x) * self.scale,
            TITLE + self.height - (p.y - self.min.y) * self.scale,
        )
    }

    /// Plan points as an SVG `points` list of pixels.
    fn points(&self, points: &[Vector2<f64>]) -> String {
        points
            .iter()
            .map(|p| {
                let (x, y) = self.px(p);
                format!("{x:.2},{y:.2}")
            })
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The picture's height, pixels.
    fn total_height(&self) -> f64 {
        TITLE + self.height + self.legend
    }
}

/// A 2σ ellipse of `covariance` about `at`, enlarged by the view's factor.
fn ellipse(
    s: &mut String,
    view: &View,
    at: &Vector2<f64>,
    covariance: &Matrix2<f64>,
    colour: &str,
) {
    if let Some((a, b, angle)) = two_sigma_axes(covariance) {
        let (x, y) = view.px(at);
        let k = view.enlargement * view.scale;
        let _ = writeln!(
            s,
            r#"<ellipse cx="{x:.2}" cy="{y:.2}" rx="{:.2}" ry="{:.2}" transform="rotate({:.3} {x:.2} {y:.2})" fill="none" stroke="{colour}" stroke-width="2"/>"#,
            (a * k).max(0.5),
            (b * k).max(0.5),
            -angle.to_degrees()
        );
    }
}

/// The site plan as an SVG document.
pub fn site_plan_svg(plan: &SitePlan) -> String {
    let view = View::of(plan);
    let height = view.total_height();
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height:.0}" viewBox="0 0 {WIDTH} {height:.0}" font-family="DejaVu Sans, Arial, sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="100%" height="100%" fill="white"/><text x="{:.1}" y="24" text-anchor="middle" font-size="15">{}</text>"#,
        WIDTH / 2.0,
        escape(&plan.title)
    );
    if let Some((c, r)) = plan.reach {
        let (x, y) = view.px(&c);
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.2}" cy="{y:.2}" r="{:.2}" fill="#f4f4f4" stroke="#bbb" stroke-dasharray="4 3"/>"##,
            r * view.scale
        );
    }
    for o in &plan.obstacles {
        let _ = writeln!(
            s,
            r##"<polygon points="{}" fill="#555" fill-opacity="0.35" stroke="#333"/>"##,
            view.points(o)
        );
    }
    let (sx, sy) = view.px(&plan.station);
    for p in plan.points.iter().filter(|p| p.kind != PointKind::Missed) {
        let (x, y) = view.px(&p.at);
        let _ = writeln!(
            s,
            r##"<line x1="{sx:.2}" y1="{sy:.2}" x2="{x:.2}" y2="{y:.2}" stroke="#999" stroke-width="1"/>"##
        );
    }
    if plan.sweep.len() >= 2 {
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2.5"/>"#,
            view.points(&plan.sweep),
            hex(SWEEP_COLOUR)
        );
        // Its waypoints: the first, locked onto, filled; the others ringed.
        for (i, w) in plan.sweep.iter().enumerate() {
            let (x, y) = view.px(w);
            let fill = if i == 0 {
                hex(SWEEP_COLOUR)
            } else {
                "white".into()
            };
            let _ = writeln!(
                s,
                r#"<circle cx="{x:.2}" cy="{y:.2}" r="4" fill="{fill}" stroke="{}" stroke-width="2"/>"#,
                hex(SWEEP_COLOUR)
            );
        }
    }
    for (i, p) in plan.points.iter().enumerate() {
        let (x, y) = view.px(&p.at);
        let _ = writeln!(
            s,
            r##"<text x="{:.2}" y="{:.2}" font-size="10" fill="#333">{}</text>"##,
            x + 6.0,
            y - 5.0,
            i + 1
        );
        match p.kind {
            PointKind::Missed => {
                let _ = writeln!(
                    s,
                    r#"<path d="M{:.2},{:.2}l8,8m0,-8l-8,8" stroke="{}" stroke-width="2"/>"#,
                    x - 4.0,
                    y - 4.0,
                    hex(MISSED_COLOUR)
                );
            }
            kind => {
                let colour = match kind {
                    PointKind::Planned => PLANNED_COLOUR,
                    PointKind::Rejected => REJECTED_COLOUR,
                    _ => MEASURED_COLOUR,
                };
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.2}" cy="{y:.2}" r="4" fill="{}"/>"#,
                    hex(colour)
                );
            }
        }
    }
    for t in &plan.targets {
        let (x, y) = view.px(&t.at);
        ellipse(&mut s, &view, &t.at, &t.covariance, &hex(TARGET_COLOUR));
        let _ = writeln!(
            s,
            r#"<path d="M{:.2},{y:.2}h10M{x:.2},{:.2}v10" stroke="{}" stroke-width="1"/>"#,
            x - 5.0,
            y - 5.0,
            hex(TARGET_COLOUR)
        );
    }
    for t in &plan.ties {
        let (x, y) = view.px(&t.at);
        ellipse(&mut s, &view, &t.at, &t.covariance, &hex(TIE_COLOUR));
        let _ = writeln!(
            s,
            r#"<path d="M{x:.2},{:.2}l5,5l-5,5l-5,-5z" fill="{}"/>"#,
            y - 5.0,
            hex(TIE_COLOUR)
        );
    }
    for b in &plan.earlier_stops {
        base_mark(&mut s, &view, b, &hex(EARLIER_COLOUR));
    }
    if let Some(b) = &plan.base {
        base_mark(&mut s, &view, b, &hex(BASE_COLOUR));
    }
    let _ = writeln!(
        s,
        r#"<path d="M{sx:.2},{:.2}l7,12h-14z" fill="{}"/>"#,
        sy - 7.0,
        hex(STATION_COLOUR)
    );
    legend(&mut s, plan, &view);
    s.push_str("</svg>\n");
    s
}

/// A robot base: its mark, its x axis (0.5 m), the ±2σ wedge of its heading and its 2σ
/// ellipse, enlarged, in `colour`.
fn base_mark(s: &mut String, view: &View, b: &BaseMark, colour: &str) {
    let (x, y) = view.px(&b.at);
    let arm = 0.5 * view.scale;
    if let Some(sigma) = b.heading_sigma.filter(|s| s.is_finite()) {
        let half = (2.0 * sigma * view.enlargement).min(std::f64::consts::FRAC_PI_4);
        let end = |a: f64| (x + arm * a.cos(), y - arm * a.sin());
        let ((x1, y1), (x2, y2)) = (end(b.heading - half), end(b.heading + half));
        let _ = writeln!(
            s,
            r#"<path d="M{x:.2},{y:.2}L{x1:.2},{y1:.2}A{arm:.2},{arm:.2} 0 0 0 {x2:.2},{y2:.2}Z" fill="{colour}" fill-opacity="0.25" stroke="none"/>"#
        );
    }
    let _ = writeln!(
        s,
        r#"<line x1="{x:.2}" y1="{y:.2}" x2="{:.2}" y2="{:.2}" stroke="{colour}" stroke-width="2"/><rect x="{:.2}" y="{:.2}" width="10" height="10" fill="{colour}"/>"#,
        x + arm * b.heading.cos(),
        y - arm * b.heading.sin(),
        x - 5.0,
        y - 5.0
    );
    if let Some(c) = &b.covariance {
        ellipse(s, view, &b.at, c, colour);
    }
}

/// The legend, the scale bar and the notes, in the band under the drawing.
fn legend(s: &mut String, plan: &SitePlan, view: &View) {
    let top = TITLE + view.height + 16.0;
    // The scale bar: a round length near a fifth of the drawing.
    let length = nice_below((WIDTH - 2.0 * MARGIN) / 5.0 / view.scale);
    let bar = length * view.scale;
    let _ = writeln!(
        s,
        r#"<path d="M{MARGIN},{top:.1}h{bar:.2}M{MARGIN},{:.1}v8M{:.2},{:.1}v8" stroke="black" stroke-width="2"/><text x="{:.1}" y="{:.1}">{} m ({}, plan view)</text>"#,
        top - 4.0,
        MARGIN + bar,
        top - 4.0,
        MARGIN + bar + 8.0,
        top + 4.0,
        trim(length),
        escape(&plan.frame)
    );
    let has = |kind: PointKind| plan.points.iter().any(|p| p.kind == kind);
    let entries: Vec<(&str, String)> = [
        (true, "station", STATION_COLOUR),
        (plan.base.is_some(), "robot base, its x axis", BASE_COLOUR),
        (has(PointKind::Measured), "measured point", MEASURED_COLOUR),
        (has(PointKind::Planned), "planned point", PLANNED_COLOUR),
        (has(PointKind::Rejected), "rejected point", REJECTED_COLOUR),
        (has(PointKind::Missed), "missed point (×)", MISSED_COLOUR),
        (!plan.targets.is_empty(), "target", TARGET_COLOUR),
        (plan.sweep.len() >= 2, "tracking sweep", SWEEP_COLOUR),
        (
            !plan.earlier_stops.is_empty(),
            "earlier stop",
            EARLIER_COLOUR,
        ),
        (!plan.ties.is_empty(), "tie point", TIE_COLOUR),
    ]
    .into_iter()
    .filter(|(shown, _, _)| *shown)
    .map(|(_, name, colour)| (name, hex(colour)))
    .collect();
    for (i, (name, colour)) in entries.iter().enumerate() {
        let (x, y) = (
            MARGIN + (i % 4) as f64 * 180.0,
            top + 24.0 + (i / 4) as f64 * 18.0,
        );
        let _ = writeln!(
            s,
            r#"<rect x="{x:.1}" y="{:.1}" width="10" height="10" fill="{colour}"/><text x="{:.1}" y="{:.1}">{name}</text>"#,
            y - 9.0,
            x + 14.0,
            y
        );
    }
    let k = trim(view.enlargement);
    let wedge = plan.base.is_some_and(|b| b.heading_sigma.is_some());
    let mut lines = vec![
        format!(
            "ellipses: the 2σ horizontal error, drawn {k}× larger{}",
            if wedge {
                format!("; the base's heading wedge: ±2σ, {k}× too")
            } else {
                String::new()
            }
        ),
        format!(
            "grey lines: lines of sight · shaded: obstacles · dashed circle: the arm's reach{}",
            if plan.sweep.len() >= 2 {
                " · rings: the sweep's waypoints, the first filled"
            } else {
                ""
            }
        ),
    ];
    lines.extend(plan.notes.iter().cloned());
    for (i, line) in lines.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<text x="{MARGIN}" y="{:.1}" font-size="11">{}</text>"#,
            top + 70.0 + i as f64 * 15.0,
            escape(line)
        );
    }
}

/// A number without a trailing `.0`.
fn trim(v: f64) -> String {
    let text = format!("{v:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Text made safe for XML.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The horizontal block of a 3×3 covariance.
fn horizontal(c: &Matrix3<f64>) -> Matrix2<f64> {
    c.fixed_view::<2, 2>(0, 0).into_owned()
}

/// The footprint of a box seen through `pose` (its four lower corners, in order).
fn footprint<F, T>(b: &Aabb, pose: &Pose<F, T>) -> Vec<Vector2<f64>> {
    [
        (b.min.x, b.min.y),
        (b.max.x, b.min.y),
        (b.max.x, b.max.y),
        (b.min.x, b.max.y),
    ]
    .into_iter()
    .map(|(x, y)| pose.transform_point(&Vector3::new(x, y, b.min.z)).xy())
    .collect()
}

/// `tsloc plan`'s picture, in the robot's base frame: the base the datum, the station where the
/// site file puts it, the planned points with their lines of sight, the targets with the
/// predicted 2σ ellipses of the plan's covariance.
pub fn plan_site_plan(outcome: &PlanOutcome, site: &tsloc::plan_file::SiteFile) -> SitePlan {
    let p = &outcome.plan;
    // The plan's covariance is in a station frame with the base's axes.
    let design = PoseWithCovariance::<Base, Station>::new(
        Pose::new(tsloc_solver::nalgebra::Rotation3::identity(), -site.station),
        p.covariance,
    );
    SitePlan {
        title: format!(
            "tsloc plan: {} points ({}), predicted RMS 1σ at the targets {:.2} mm",
            p.points.len(),
            p.method.name(),
            p.rms_horizontal_sigma * 1e3
        ),
        frame: "robot base frame".into(),
        station: site.station.xy(),
        base: Some(BaseMark {
            at: Vector2::zeros(),
            heading: 0.0,
            covariance: None,
            heading_sigma: None,
        }),
        reach: Some((Vector2::zeros(), site.workspace.r)),
        obstacles: site
            .obstacles
            .iter()
            .map(|b| footprint(b, &Pose::<Base, Base>::identity()))
            .collect(),
        points: p
            .points
            .iter()
            .map(|q| PointMark {
                at: q.xy(),
                kind: PointKind::Planned,
            })
            .collect(),
        targets: site
            .targets
            .iter()
            .map(|q| TargetMark {
                at: q.xy(),
                covariance: horizontal(&design.transform_point(q).1),
            })
            .collect(),
        sweep: outcome.sweep.as_ref().map_or_else(Vec::new, |swept| {
            swept.plan.waypoints.iter().map(|q| q.xy()).collect()
        }),
        earlier_stops: Vec::new(),
        ties: Vec::new(),
        notes: outcome.sweep.as_ref().map_or_else(Vec::new, sweep_notes),
    }
}

/// A planned sweep's lines under the legend: what it takes and gives, against the static
/// points swept; the targets' ellipses are the static plan's.
fn sweep_notes(swept: &tsloc::plan_file::SweepOutcome) -> Vec<String> {
    let p = &swept.plan;
    let budget = crate::text::budget_note(swept);
    let against = match &swept.static_points_swept {
        Ok(q) => format!(
            "the static plan's {} points swept in the same tour: {:.2} mm, {:.2} ms, in {:.1} s",
            q.waypoints.len(),
            q.rms_horizontal_sigma * 1e3,
            q.time_offset_sigma * 1e3,
            q.duration_s
        ),
        Err(_) => "the static plan's points swept in the same tour: no sweep".into(),
    };
    vec![
        format!(
            "tracking sweep: {} waypoints, {} samples in {:.1} s{budget}, no nearer the station than {:.2} m",
            p.waypoints.len(),
            p.samples,
            p.duration_s,
            p.nearest_range
        ),
        format!(
            "its predicted RMS 1σ at the targets {:.2} mm, the time offset's {:.2} ms",
            p.rms_horizontal_sigma * 1e3,
            p.time_offset_sigma * 1e3
        ),
        against,
        "the targets' ellipses: the static plan's".into(),
    ]
}

/// What `tsloc localize`'s picture is drawn from besides the site file.
pub struct LocalizedPlan<'a> {
    /// The registration station ← base.
    pub pose: &'a PoseWithCovariance<Base, Station>,
    /// The points measured, each with whether the blunder tests left it out.
    pub measured: Vec<([f64; 3], bool)>,
    /// The points not measured, base frame, m.
    pub missed: Vec<[f64; 3]>,
    /// A tracking sweep's waypoints, base frame, m.
    pub sweep: Vec<[f64; 3]>,
    /// The title.
    pub title: String,
    /// Lines under the legend.
    pub notes: Vec<String>,
}

/// `tsloc localize`'s picture, in the station's frame: the station at the origin, the base where
/// the registration puts it with its 2σ ellipse and heading wedge, the measured points (from
/// their polar observations) with their lines of sight, the missed ones where they were
/// commanded, the targets with their predicted 2σ ellipses, the site file's obstacles and the
/// arm's reach where the pose puts them.
pub fn localized_site_plan(site: &tsloc::site::SessionConfig, l: &LocalizedPlan<'_>) -> SitePlan {
    drawn_in(site, l, (l.pose, &Pose::identity()), "station frame")
}

/// A localisation drawn in frame `T`: `pose` puts the base there (with its covariance there),
/// `station` the instrument whose polar observations `l` holds.
fn drawn_in<T>(
    site: &tsloc::site::SessionConfig,
    l: &LocalizedPlan<'_>,
    (pose, station): (&PoseWithCovariance<Base, T>, &Pose<Station, T>),
    frame: &str,
) -> SitePlan {
    let r = pose.pose.rotation();
    let base_cov = pose.covariance.fixed_view::<3, 3>(3, 3).into_owned();
    let at_base = |p: &[f64; 3]| pose.pose.transform_point(&Vector3::from(*p)).xy();
    let w = site.robot.workspace;
    SitePlan {
        title: l.title.clone(),
        frame: frame.into(),
        station: station.translation().xy(),
        base: Some(BaseMark {
            at: pose.pose.translation().xy(),
            heading: r[(1, 0)].atan2(r[(0, 0)]),
            covariance: Some(horizontal(&base_cov)),
            heading_sigma: Some(pose.covariance[(2, 2)].max(0.0).sqrt()),
        }),
        reach: Some((at_base(&[0.0, 0.0, w.h]), w.r)),
        obstacles: site
            .task
            .obstacles
            .iter()
            .map(|b| {
                footprint(
                    &Aabb::new(Vector3::from(b.min), Vector3::from(b.max)),
                    &pose.pose,
                )
            })
            .collect(),
        points: l
            .measured
            .iter()
            .map(|(o, rejected)| PointMark {
                at: station
                    .transform_point(
                        &tsloc_solver::PolarObservation::new(o[0], o[1], o[2]).to_cartesian(),
                    )
                    .xy(),
                kind: if *rejected {
                    PointKind::Rejected
                } else {
                    PointKind::Measured
                },
            })
            .chain(l.missed.iter().map(|p| PointMark {
                at: at_base(p),
                kind: PointKind::Missed,
            }))
            .collect(),
        targets: site
            .task
            .targets
            .iter()
            .map(|q| {
                let (at, c) = pose.transform_point(&Vector3::from(*q));
                TargetMark {
                    at: at.xy(),
                    covariance: horizontal(&c),
                }
            })
            .collect(),
        sweep: l.sweep.iter().map(at_base).collect(),
        earlier_stops: Vec::new(),
        ties: Vec::new(),
        notes: l.notes.clone(),
    }
}

/// A stop as a network report gives it (its 1σ per axis, no correlations), as a base mark.
fn reported_stop(p: &tsloc::report::PoseReport) -> BaseMark {
    let [sx, sy, _] = p.sigma_translation_mm.map(|s| s * 1e-3);
    BaseMark {
        at: Vector2::new(p.translation_m[0], p.translation_m[1]),
        heading: p.rotation_rpy_rad[2],
        covariance: Some(Matrix2::new(sx * sx, 0.0, 0.0, sy * sy)),
        heading_sigma: Some(p.sigma_rotation_mrad[2] * 1e-3),
    }
}

/// A network run's picture, in the first setup's frame (the session's site frame): this run's
/// station where the adjustment puts it, this stop's base with its full covariance, the earlier
/// stops and the ties as adjusted (their 1σ per axis), this run's points from their polar
/// observations, the targets with their predicted 2σ ellipses at this stop.
pub fn network_site_plan(
    site: &tsloc::site::SessionConfig,
    run: &tsloc::network_localize::NetworkRun,
    l: &LocalizedPlan<'_>,
) -> SitePlan {
    SitePlan {
        earlier_stops: run
            .report
            .stops
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != run.report.stop)
            .map(|(_, p)| reported_stop(p))
            .collect(),
        ties: run
            .report
            .ties
            .iter()
            .map(|t| {
                let [sx, sy, _] = t.sigma_mm.map(|s| s * 1e-3);
                TargetMark {
                    at: Vector2::new(t.site_m[0], t.site_m[1]),
                    covariance: Matrix2::new(sx * sx, 0.0, 0.0, sy * sy),
                }
            })
            .collect(),
        ..drawn_in(site, l, (&run.stop, &run.setup), "the first setup's frame")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pixels::{blank, render, shows};
    use tsloc_solver::nalgebra::Rotation2;

    /// A file of the repository's `examples/`.
    fn example(path: &str) -> Vec<u8> {
        std::fs::read(format!(
            "{}/../../examples/{path}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    }

    /// A covariance of 1σ `major` and `minor` (m), the major axis at `angle` (rad).
    fn covariance(major: f64, minor: f64, angle: f64) -> Matrix2<f64> {
        let r = Rotation2::new(angle).into_inner();
        r * Matrix2::new(major * major, 0.0, 0.0, minor * minor) * r.transpose()
    }

    /// The station at the origin, the base at (5, 3) m looking down the picture with 10 × 5 mm
    /// (1σ) at 30°, a target at (8, 6) m with 2 mm.
    fn plan() -> SitePlan {
        SitePlan {
            title: "test".into(),
            frame: "station frame".into(),
            station: Vector2::zeros(),
            base: Some(BaseMark {
                at: Vector2::new(5.0, 3.0),
                heading: -std::f64::consts::FRAC_PI_2,
                covariance: Some(covariance(0.010, 0.005, 30f64.to_radians())),
                heading_sigma: None,
            }),
            targets: vec![TargetMark {
                at: Vector2::new(8.0, 6.0),
                covariance: covariance(0.002, 0.002, 0.0),
            }],
            ..SitePlan::default()
        }
    }

    #[test]
    fn the_base_and_its_ellipse_are_drawn_where_and_as_large_as_the_pose_says() {
        let plan = plan();
        let view = View::of(&plan);
        // 8 × 6 m, 10 % either side: 9.6 × 7.2 m into 720 px, 75 px/m; the largest 2σ
        // semi-axis (20 mm) enlarged to at most 5 % of the 720 px: 24×, rounded down to 20×.
        assert!((view.scale - 75.0).abs() < 1e-9, "{view:?}");
        assert_eq!(view.enlargement, 20.0);
        let pixmap = render(&site_plan_svg(&plan));
        let (bx, by) = view.px(&Vector2::new(5.0, 3.0));
        assert!(shows(&pixmap, (bx, by), BASE_COLOUR), "the base's mark");
        // 2σ × 20 × 75 px/m: 30 px along 30° (y up in the site, down in the picture), 15 px
        // across; nothing of it inside or beyond.
        let along = |r: f64, degrees: f64| {
            let a = degrees.to_radians();
            (bx + r * a.cos(), by - r * a.sin())
        };
        assert!(shows(&pixmap, along(30.0, 30.0), BASE_COLOUR));
        assert!(shows(&pixmap, along(-30.0, 30.0), BASE_COLOUR));
        assert!(shows(&pixmap, along(15.0, 120.0), BASE_COLOUR));
        for (r, degrees) in [(22.0, 30.0), (38.0, 30.0), (25.0, 120.0)] {
            assert!(blank(&pixmap, along(r, degrees)), "{r} px at {degrees}°");
        }
        // The target's 2σ circle: 4 mm × 20 × 75 = 6 px.
        let (tx, ty) = view.px(&Vector2::new(8.0, 6.0));
        assert!(shows(&pixmap, (tx + 6.0, ty + 0.0), TARGET_COLOUR));
        assert!(shows(&pixmap, (tx - 6.0, ty), TARGET_COLOUR));
        assert!(!shows(&pixmap, (tx + 10.0, ty), TARGET_COLOUR));
        // The station where it stands, a line of sight to nothing (no points).
        let (sx, sy) = view.px(&Vector2::zeros());
        assert!(shows(&pixmap, (sx, sy), STATION_COLOUR));
    }

    #[test]
    fn points_are_marked_by_what_became_of_them_and_missed_ones_have_no_line_of_sight() {
        let mut plan = plan();
        plan.points = vec![
            PointMark {
                at: Vector2::new(4.0, 1.0),
                kind: PointKind::Measured,
            },
            PointMark {
                at: Vector2::new(6.0, 1.0),
                kind: PointKind::Missed,
            },
        ];
        plan.sweep = vec![Vector2::new(4.0, 5.0), Vector2::new(6.0, 5.0)];
        let view = View::of(&plan);
        let pixmap = render(&site_plan_svg(&plan));
        let at = |x: f64, y: f64| view.px(&Vector2::new(x, y));
        assert!(shows(&pixmap, at(4.0, 1.0), MEASURED_COLOUR));
        // The line of sight to the measured point, halfway; none to the missed one.
        assert!(!blank(&pixmap, at(2.0, 0.5)));
        assert!(blank(&pixmap, at(3.0, 0.5)));
        assert!(!shows(&pixmap, at(6.0, 1.0), MEASURED_COLOUR));
        assert!(shows(&pixmap, at(5.0, 5.0), SWEEP_COLOUR));
    }

    #[test]
    fn the_heading_wedge_opens_about_the_base_x_axis_by_its_enlarged_2_sigma() {
        let mut plan = plan();
        // 1σ 2 mrad: ±4 mrad, 20× (the view's factor): ±80 mrad, ±4.6° about 45°.
        plan.base = plan.base.map(|b| BaseMark {
            heading: 45f64.to_radians(),
            heading_sigma: Some(0.002),
            ..b
        });
        let view = View::of(&plan);
        assert_eq!(view.enlargement, 20.0);
        let pixmap = render(&site_plan_svg(&plan));
        let (bx, by) = view.px(&Vector2::new(5.0, 3.0));
        // Inside the wedge beyond the ellipse (30 px) and the axis line: 34 px out at 45° + 3°,
        // tinted; at 45° + 10° and on the other side of the base, nothing.
        let along = |r: f64, degrees: f64| {
            let a = degrees.to_radians();
            (bx + r * a.cos(), by - r * a.sin())
        };
        let tint = [0xf5, 0xc9, 0xc9];
        assert!(shows(&pixmap, along(34.0, 48.0), tint), "inside the wedge");
        assert!(blank(&pixmap, along(34.0, 55.0)), "beyond its edge");
        assert!(blank(&pixmap, along(34.0, 225.0)), "behind the base");
    }

    #[test]
    fn a_networks_earlier_stops_and_ties_are_drawn_with_their_ellipses() {
        let mut plan = plan();
        plan.earlier_stops = vec![reported_stop(&tsloc::report::PoseReport {
            translation_m: [2.0, 6.0, 0.0],
            rotation_rpy_rad: [0.0, 0.0, 0.0],
            sigma_rotation_mrad: [0.1, 0.1, 0.5],
            sigma_translation_mm: [4.0, 2.0, 1.0],
        })];
        plan.ties = vec![TargetMark {
            at: Vector2::new(1.0, 5.0),
            covariance: covariance(0.003, 0.003, 0.0),
        }];
        let stop = plan.earlier_stops[0];
        assert_eq!(stop.covariance, Some(Matrix2::new(16e-6, 0.0, 0.0, 4e-6)));
        assert_eq!(stop.heading_sigma, Some(0.5e-3));
        let view = View::of(&plan);
        // The same 8 × 6 m and the base's 20 mm the largest: 75 px/m, 20×.
        assert_eq!((view.scale, view.enlargement), (75.0, 20.0));
        let pixmap = render(&site_plan_svg(&plan));
        let (ex, ey) = view.px(&Vector2::new(2.0, 6.0));
        assert!(shows(&pixmap, (ex, ey), EARLIER_COLOUR));
        // Its 2σ: 8 mm × 20 × 75 px/m = 12 px along x, 6 px along y (up in the picture).
        assert!(shows(&pixmap, (ex - 12.0, ey), EARLIER_COLOUR));
        assert!(
            shows(&pixmap, (ex, ey - 6.0), EARLIER_COLOUR)
                || shows(&pixmap, (ex, ey + 6.0), EARLIER_COLOUR)
        );
        assert!(blank(&pixmap, (ex - 16.0, ey)));
        // The tie's diamond and its 2σ circle, 6 mm × 1500 = 9 px.
        let (tx, ty) = view.px(&Vector2::new(1.0, 5.0));
        assert!(shows(&pixmap, (tx, ty), TIE_COLOUR));
        assert!(shows(&pixmap, (tx - 9.0, ty), TIE_COLOUR));
        assert!(blank(&pixmap, (tx - 13.0, ty)));
    }

    #[test]
    fn a_localisation_is_drawn_in_the_station_frame_where_its_pose_puts_the_base() {
        let text = String::from_utf8(example("localize/paper-site-sim.toml")).unwrap();
        let site = tsloc::site::SessionConfig::from_toml(&text).unwrap();
        let yaw = 30f64.to_radians();
        let pose = PoseWithCovariance::new(
            Pose::<Base, Station>::new(
                tsloc_solver::nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw),
                Vector3::new(5.0, 3.0, -1.5),
            ),
            // Every variance its own: the rotation's (rad²) first, then the translation's (m²).
            tsloc_solver::nalgebra::Matrix6::from_diagonal(&tsloc_solver::nalgebra::Vector6::new(
                1e-8, 2e-8, 3e-8, 4e-6, 5e-6, 6e-6,
            )),
        );
        let l = LocalizedPlan {
            pose: &pose,
            measured: vec![([0.0, std::f64::consts::FRAC_PI_2, 4.0], true)],
            missed: vec![[1.0, 0.0, 1.0]],
            sweep: Vec::new(),
            title: String::new(),
            notes: Vec::new(),
        };
        let drawn = localized_site_plan(&site, &l);
        let base = drawn.base.expect("the base");
        assert!((base.at - Vector2::new(5.0, 3.0)).norm() < 1e-12);
        assert!((base.heading - yaw).abs() < 1e-12);
        assert!((base.heading_sigma.unwrap() - 3e-8f64.sqrt()).abs() < 1e-15);
        assert_eq!(
            base.covariance.unwrap(),
            Matrix2::new(4e-6, 0.0, 0.0, 5e-6),
            "the translation's horizontal block"
        );
        // Hz 0 is the station's +y: 4 m along it, level.
        assert!((drawn.points[0].at - Vector2::new(0.0, 4.0)).norm() < 1e-9);
        assert_eq!(drawn.points[0].kind, PointKind::Rejected);
        let missed = Vector2::new(5.0 + yaw.cos(), 3.0 + yaw.sin());
        assert!((drawn.points[1].at - missed).norm() < 1e-12);
        assert_eq!(drawn.targets.len(), site.task.targets.len());
    }

    #[test]
    fn a_plans_targets_carry_the_predicted_error_the_plan_reports() {
        let file =
            tsloc::plan_file::SiteFile::from_json(&example("plan/wall-and-columns.json")).unwrap();
        let outcome = tsloc::plan_file::run_plan(&file).unwrap();
        let drawn = plan_site_plan(&outcome, &file);
        assert_eq!(drawn.points.len(), outcome.plan.points.len());
        assert_eq!(drawn.station, file.station.xy());
        for (t, predicted) in drawn.targets.iter().zip(&outcome.plan.predicted) {
            let c = Matrix3::from_fn(|i, j| {
                if i < 2 && j < 2 {
                    t.covariance[(i, j)]
                } else {
                    0.0
                }
            });
            let sigma = tsloc_solver::horizontal_sigma(&c);
            assert!(
                (sigma - predicted.horizontal_sigma).abs()
                    < 1e-9 * predicted.horizontal_sigma.max(1e-3),
                "{sigma} against {}",
                predicted.horizontal_sigma
            );
        }
    }

    #[test]
    fn a_planned_sweep_is_drawn_through_its_waypoints_with_its_figures_under_the_legend() {
        let file =
            tsloc::plan_file::SiteFile::from_json(&example("plan/tracking-sweep.json")).unwrap();
        let outcome = tsloc::plan_file::run_plan(&file).unwrap();
        let swept = outcome.sweep.as_ref().expect("the file plans a sweep");
        let drawn = plan_site_plan(&outcome, &file);
        let waypoints: Vec<Vector2<f64>> = swept.plan.waypoints.iter().map(|q| q.xy()).collect();
        assert_eq!(drawn.sweep, waypoints);
        let rms = format!("{:.2} mm", swept.plan.rms_horizontal_sigma * 1e3);
        assert!(
            drawn.notes.iter().any(|n| n.contains(&rms)),
            "{:?}",
            drawn.notes
        );
        // The path's colour halfway along each line.
        let view = View::of(&drawn);
        let pixmap = render(&site_plan_svg(&drawn));
        for w in waypoints.windows(2) {
            let mid = view.px(&((w[0] + w[1]) / 2.0));
            assert!(shows(&pixmap, mid, SWEEP_COLOUR), "{w:?}");
        }
        // Without a sweep in the file, no path and no notes.
        let plain =
            tsloc::plan_file::SiteFile::from_json(&example("plan/wall-and-columns.json")).unwrap();
        let drawn = plan_site_plan(&tsloc::plan_file::run_plan(&plain).unwrap(), &plain);
        assert!(drawn.sweep.is_empty() && drawn.notes.is_empty());
    }
}
