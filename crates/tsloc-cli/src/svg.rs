//! The demo's picture (like the paper's Fig. 7): the deviation per cycle of every method with
//! its own 1σ as an error bar, and below it the device seconds each localisation took, with
//! continuous tracking's time offset against the simulator's truth.

use std::fmt::Write as _;

use tsloc_experiment::DemoReport;

const COLOURS: [&str; 4] = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd"];

/// The picture's size and margins, pixels.
const WIDTH: f64 = 640.0;
const HEIGHT: f64 = 720.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;

/// One panel's vertical extent and value scale: value 0 at `bottom`, `max` at `top`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Panel {
    top: f64,
    bottom: f64,
    max: f64,
    step: f64,
}

impl Panel {
    /// A panel from `top` to `bottom` (pixels) whose ticks cover `peak` in at most six steps
    /// of 1, 2 or 5 × 10ᵏ.
    fn covering(top: f64, bottom: f64, peak: f64) -> Self {
        let peak = if peak.is_finite() && peak > 0.0 {
            peak
        } else {
            1.0
        };
        let magnitude = 10f64.powf(peak.log10().floor() - 1.0);
        let step = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
            .into_iter()
            .map(|m| m * magnitude)
            .find(|s| peak / s <= 6.0)
            .unwrap_or(100.0 * magnitude);
        Self {
            top,
            bottom,
            max: (peak / step).ceil() * step,
            step,
        }
    }

    /// The pixel row of `value` (clamped into the panel).
    pub(crate) fn y(&self, value: f64) -> f64 {
        let v = value.clamp(0.0, self.max);
        self.top + (1.0 - v / self.max) * (self.bottom - self.top)
    }

    /// Grid lines with their values, the axes, the panel's title and its y label.
    fn frame(&self, s: &mut String, title: &str, label: &str) {
        let mut v = 0.0;
        while v <= self.max + 1e-9 {
            let yy = self.y(v);
            let _ = writeln!(
                s,
                r##"<line x1="{LEFT}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                WIDTH - RIGHT,
                LEFT - 6.0,
                yy + 4.0,
                trim(v)
            );
            v += self.step;
        }
        let middle = (self.top + self.bottom) / 2.0;
        let _ = writeln!(
            s,
            r#"<line x1="{LEFT}" y1="{}" x2="{LEFT}" y2="{}" stroke="black"/><line x1="{LEFT}" y1="{}" x2="{:.1}" y2="{}" stroke="black"/>"#,
            self.top,
            self.bottom,
            self.bottom,
            WIDTH - RIGHT,
            self.bottom
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="14">{title}</text><text x="18" y="{middle:.1}" text-anchor="middle" transform="rotate(-90 18 {middle:.1})">{label}</text>"#,
            WIDTH / 2.0,
            self.top - 14.0
        );
    }
}

/// A tick's value without a trailing `.0`.
fn trim(v: f64) -> String {
    let text = format!("{v:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Where everything of [`demo_plot`] is: the cycles' columns and the two panels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    cycles: usize,
    /// The deviation with its error bars, mm.
    pub(crate) deviation: Panel,
    /// The device seconds per localisation.
    pub(crate) device: Panel,
}

impl Layout {
    /// The layout for `r`'s methods and cycles.
    pub(crate) fn of(r: &DemoReport) -> Self {
        let cycles = r
            .methods
            .iter()
            .map(|m| m.cycles_mm.len().max(m.device_s.len()))
            .max()
            .unwrap_or(0)
            .max(1);
        // A value that is not a number is not drawn, and does not set the scale.
        let deviation_peak = r
            .methods
            .iter()
            .flat_map(|m| {
                m.cycles_mm
                    .iter()
                    .zip(m.sigma_mm.iter().chain(std::iter::repeat(&0.0)))
                    .map(|(v, s)| v + if s.is_finite() { *s } else { 0.0 })
            })
            .filter(|v| v.is_finite())
            .fold(1.0, f64::max);
        let device_peak = r
            .methods
            .iter()
            .flat_map(|m| m.device_s.iter())
            .copied()
            .filter(|v| v.is_finite())
            .fold(1.0, f64::max);
        Self {
            cycles,
            deviation: Panel::covering(60.0, 380.0, deviation_peak),
            device: Panel::covering(460.0, 640.0, device_peak),
        }
    }

    /// The column of cycle `c` (1-based): the deviation's points are on it.
    pub(crate) fn x(&self, c: usize) -> f64 {
        let width = WIDTH - LEFT - RIGHT;
        LEFT + (c as f64 - 0.5) / self.cycles as f64 * width
    }

    /// Where method `i`'s (of `methods`) point and error bar are at cycle `c`: beside the
    /// others', so that the bars do not hide each other.
    pub(crate) fn point_x(&self, c: usize, i: usize, methods: usize) -> f64 {
        self.x(c) + (i as f64 - (methods.max(1) - 1) as f64 / 2.0) * 6.0
    }

    /// The horizontal extent of method `i`'s bar (of `methods`) at cycle `c`.
    pub(crate) fn bar(&self, c: usize, i: usize, methods: usize) -> (f64, f64) {
        let column = (WIDTH - LEFT - RIGHT) / self.cycles as f64;
        let width = column * 0.8 / methods.max(1) as f64;
        let start = self.x(c) - column * 0.4 + width * i as f64;
        (start, start + width * 0.9)
    }
}

/// The demo's picture: per method its deviation per cycle with its own 1σ as an error bar,
/// and the device seconds each localisation took; the legend names the methods, and tracking's
/// time offset against the truth is written under the bars.
pub fn demo_plot(r: &DemoReport) -> String {
    let layout = Layout::of(r);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="{WIDTH}" height="{HEIGHT}" fill="white"/>"#
    );
    layout.deviation.frame(
        &mut s,
        "XY deviation of the working point, Procedure A against B (bars: the method's own 1σ)",
        "deviation (mm)",
    );
    layout.device.frame(
        &mut s,
        "Device seconds per localisation (the devices' own speed)",
        "device time (s)",
    );
    for panel in [&layout.deviation, &layout.device] {
        for c in 1..=layout.cycles {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{c}</text>"#,
                layout.x(c),
                panel.bottom + 18.0
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">cycle</text>"#,
            (LEFT + WIDTH - RIGHT) / 2.0,
            panel.bottom + 34.0
        );
    }
    let methods = r.methods.len();
    for (i, m) in r.methods.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        deviation_series(&mut s, &layout, m, (i, methods), colour);
        for (k, seconds) in m.device_s.iter().enumerate().filter(|(_, s)| s.is_finite()) {
            let (x0, x1) = layout.bar(k + 1, i, methods);
            let top = layout.device.y(*seconds);
            let _ = writeln!(
                s,
                r#"<rect x="{x0:.1}" y="{top:.1}" width="{:.1}" height="{:.1}" fill="{colour}"/>"#,
                x1 - x0,
                layout.device.bottom - top
            );
        }
        let ly = layout.deviation.top + 14.0 + 18.0 * i as f64;
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{colour}" stroke-width="2"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            LEFT + 12.0,
            LEFT + 36.0,
            LEFT + 42.0,
            ly + 4.0,
            m.name
        );
    }
    if let Some((m, offsets)) = r
        .methods
        .iter()
        .find_map(|m| m.time_offset_error_ms.as_ref().map(|o| (m, o)))
    {
        let listed: Vec<String> = offsets.iter().map(|o| format!("{o:+.2}")).collect();
        let _ = writeln!(
            s,
            r#"<text x="{LEFT}" y="{:.1}">{}: the time offset against the simulator's truth (ms),</text><text x="{LEFT}" y="{:.1}">cycle by cycle: {}</text>"#,
            layout.device.bottom + 54.0,
            m.name,
            layout.device.bottom + 70.0,
            listed.join(", ")
        );
    }
    s.push_str("</svg>\n");
    s
}

/// One method's deviation: its polyline, a point per cycle, and ±1σ bars with caps.
fn deviation_series(
    s: &mut String,
    layout: &Layout,
    m: &tsloc_experiment::MethodSeries,
    (i, methods): (usize, usize),
    colour: &str,
) {
    let panel = &layout.deviation;
    let drawn: Vec<(usize, f64)> = m
        .cycles_mm
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .collect();
    let points: Vec<(f64, f64)> = drawn
        .iter()
        .map(|(k, v)| (layout.point_x(k + 1, i, methods), panel.y(*v)))
        .collect();
    let line: Vec<String> = points
        .iter()
        .map(|(x, y)| format!("{x:.1},{y:.1}"))
        .collect();
    let _ = writeln!(
        s,
        r#"<polyline fill="none" stroke="{colour}" stroke-width="2" points="{}"/>"#,
        line.join(" ")
    );
    for ((x, y), (k, v)) in points.iter().zip(&drawn) {
        if let Some(sigma) = m.sigma_mm.get(*k).filter(|s| s.is_finite() && **s > 0.0) {
            let (high, low) = (panel.y(v + sigma), panel.y(v - sigma));
            let _ = writeln!(
                s,
                r#"<path d="M{x:.1},{high:.1}V{low:.1}M{:.1},{high:.1}h8M{:.1},{low:.1}h8" stroke="{colour}" stroke-width="1.5" fill="none"/>"#,
                x - 4.0,
                x - 4.0
            );
        }
        let _ = writeln!(
            s,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="3.5" fill="{colour}"/>"#
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tsloc_experiment::{MethodSeries, TieReport};

    fn series(
        name: &str,
        cycles_mm: [f64; 3],
        sigma_mm: [f64; 3],
        device_s: [f64; 3],
    ) -> MethodSeries {
        MethodSeries {
            name: name.into(),
            description: String::new(),
            cycles_mm: cycles_mm.to_vec(),
            truth_mm: cycles_mm.to_vec(),
            points: vec![[8, 8]; 3],
            sigma_mm: sigma_mm.to_vec(),
            device_s: device_s.to_vec(),
            time_offset_error_ms: None,
            lock_losses: None,
        }
    }

    /// The paper's method and tracking over three cycles.
    fn report() -> DemoReport {
        let mut tracking = series(
            "tsloc-tracking",
            [5.0, 8.0, 12.0],
            [2.0, 2.0, 2.0],
            [10.0, 12.0, 11.0],
        );
        tracking.time_offset_error_ms = Some(vec![0.1, -0.2, 0.3]);
        DemoReport {
            methods: vec![
                series(
                    "paper",
                    [10.0, 20.0, 40.0],
                    [5.0, 5.0, 10.0],
                    [30.0, 30.0, 30.0],
                ),
                tracking,
            ],
            procedure_b_truth_mm: vec![1.0; 3],
            site: serde_json::Value::Null,
            elapsed_s: 0.0,
            moves: 0,
            measurements: 0,
            rws_requests: None,
            ties: TieReport {
                per_pair: 0,
                ties: Vec::new(),
                pairs: Vec::new(),
                predicted_mm: Vec::new(),
                sightings: [0, 0],
            },
            warnings: Vec::new(),
        }
    }

    use crate::pixels::{render, shows};

    const RED: [u8; 3] = [0xd6, 0x27, 0x28];
    // The second method's colour.
    const BLUE: [u8; 3] = [0x1f, 0x77, 0xb4];
    const WHITE: [u8; 3] = [255, 255, 255];

    #[test]
    fn every_point_error_bar_and_bar_is_drawn_where_its_value_says() {
        let r = report();
        let layout = Layout::of(&r);
        let pixmap = render(&demo_plot(&r));
        // The deviation's scale covers the largest value plus its 1σ, 40 + 10 mm, from the
        // panel's bottom at 380 px to its top at 60: 40 mm at 124 px.
        let px = |y: f64| y.round();
        assert_eq!(px(layout.deviation.y(50.0)), 60.0);
        assert_eq!(px(layout.deviation.y(40.0)), 124.0);
        assert_eq!(px(layout.device.y(30.0)), 460.0);
        // The paper's point at cycle 3 (40 mm), its error bar from 30 to 50 mm, nothing of
        // its colour above the bar's cap.
        let x = layout.point_x(3, 0, 2);
        assert!(shows(&pixmap, (x, layout.deviation.y(40.0)), RED));
        for v in [32.0, 36.0, 44.0, 48.5] {
            assert!(shows(&pixmap, (x, layout.deviation.y(v)), RED), "{v} mm");
        }
        // Below the bar's lower cap at 30 mm nothing of the paper's at that column.
        assert!(!shows(&pixmap, (x, layout.deviation.y(27.0)), RED));
        // Tracking's point at cycle 1 (5 mm) is its own colour, beside the paper's column.
        let xt = layout.point_x(1, 1, 2);
        assert!(shows(&pixmap, (xt, layout.deviation.y(5.0)), BLUE));
        assert!((xt - layout.point_x(1, 0, 2)).abs() >= 5.0);
        // The device seconds: tracking's 12 s at cycle 2 fills its bar to 12 s and no higher;
        // the paper's 30 s at cycle 1 up to the panel's top.
        let (x0, x1) = layout.bar(2, 1, 2);
        let middle = (x0 + x1) / 2.0;
        assert!(shows(&pixmap, (middle, layout.device.y(6.0)), BLUE));
        assert!(shows(&pixmap, (middle, layout.device.y(11.5)), BLUE));
        assert!(shows(&pixmap, (middle, layout.device.y(13.0)), WHITE));
        let (p0, p1) = layout.bar(1, 0, 2);
        assert!(shows(
            &pixmap,
            ((p0 + p1) / 2.0, layout.device.y(28.0)),
            RED
        ));
        assert!(
            layout.bar(1, 1, 2).0 > p1,
            "the bars of one cycle do not overlap"
        );
    }

    #[test]
    fn a_value_that_is_not_a_number_is_left_out_and_does_not_set_the_scale() {
        let mut r = report();
        r.methods[0].cycles_mm[1] = f64::NAN;
        r.methods[0].sigma_mm[2] = f64::INFINITY;
        r.methods[1].device_s[0] = f64::NAN;
        let svg = demo_plot(&r);
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        // The scale from what is finite: 40 mm (its σ left out) and the tracking's 12 mm + 2.
        let layout = Layout::of(&r);
        assert_eq!(layout.deviation.y(40.0).round(), 60.0);
        let pixmap = render(&svg);
        assert!(shows(
            &pixmap,
            (layout.point_x(1, 0, 2), layout.deviation.y(10.0)),
            RED
        ));
    }

    #[test]
    fn tracking_time_offsets_are_written_under_the_bars() {
        let svg = demo_plot(&report());
        assert!(
            svg.contains("tsloc-tracking: the time offset against the simulator's truth (ms),")
        );
        assert!(svg.contains("cycle by cycle: +0.10, -0.20, +0.30"));
        assert!(svg.contains("bars: the method's own 1σ"));
    }
}
