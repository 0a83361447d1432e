//! Pictures rendered for tests: an SVG through resvg (a well-kept renderer from the
//! registry, text left out: no fonts are loaded), and what a pixel shows.

/// The picture rendered by resvg.
pub(crate) fn render(svg: &str) -> resvg::tiny_skia::Pixmap {
    let tree = resvg::usvg::Tree::from_str(svg, &resvg::usvg::Options::default()).unwrap();
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).unwrap();
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap
}

/// The pixels within one of (`x`, `y`) that are in the picture, demultiplied.
fn around(
    pixmap: &resvg::tiny_skia::Pixmap,
    (x, y): (f64, f64),
) -> impl Iterator<Item = resvg::tiny_skia::ColorU8> + '_ {
    let (x, y) = (x.round() as i64, y.round() as i64);
    (-1..=1)
        .flat_map(move |dx| (-1..=1).map(move |dy| (x + dx, y + dy)))
        .filter_map(|(x, y)| pixmap.pixel(u32::try_from(x).ok()?, u32::try_from(y).ok()?))
        .map(|p| p.demultiply())
}

/// Whether a pixel within one of (`x`, `y`) has `colour` (RGB, within anti-aliasing).
pub(crate) fn shows(pixmap: &resvg::tiny_skia::Pixmap, at: (f64, f64), colour: [u8; 3]) -> bool {
    let near = |a: u8, b: u8| a.abs_diff(b) < 40;
    around(pixmap, at).any(|p| {
        near(p.red(), colour[0]) && near(p.green(), colour[1]) && near(p.blue(), colour[2])
    })
}

/// Whether every pixel within one of (`x`, `y`) is white: nothing is drawn there.
pub(crate) fn blank(pixmap: &resvg::tiny_skia::Pixmap, at: (f64, f64)) -> bool {
    let white: Vec<bool> = around(pixmap, at)
        .map(|p| p.red() > 250 && p.green() > 250 && p.blue() > 250)
        .collect();
    // All nine in the picture: a place outside it shows nothing, which is no test.
    white.len() == 9 && white.iter().all(|w| *w)
}
