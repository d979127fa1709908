//! PNG plots with plotters. Text needs a TrueType font: DejaVu Sans from the system
//! (`fonts-dejavu-core`, installed by scripts/setup.sh) is registered once; without it
//! the plot is skipped with a warning rather than drawn without labels.

use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Registers the font under "sans-serif"; Err names the paths tried.
pub fn font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let bytes = FONT_PATHS
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .ok_or_else(|| {
                format!(
                    "no plot: font not found at {} (apt-get install fonts-dejavu-core)",
                    FONT_PATHS.join(" or ")
                )
            })?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "no plot: the DejaVu font did not load".to_string())
    })
    .clone()
}

/// One panel: a title, axis labels and named curves of (x, y) points.
pub struct Panel<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub curves: Vec<(&'a str, Vec<(f64, f64)>)>,
}

fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-12 * hi.abs().max(1.0));
    (lo - pad)..(hi + pad)
}

/// Draws the panels side by side into a PNG.
pub fn panels(path: &Path, panels: &[Panel]) -> Result<(), String> {
    font()?;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (560 * panels.len() as u32, 440)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let areas = root.split_evenly((1, panels.len()));
    let colours = [BLUE, RED, GREEN, MAGENTA, BLACK, CYAN];
    for (area, panel) in areas.iter().zip(panels) {
        let xs = range(panel.curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.0)));
        let ys = range(panel.curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)));
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(xs, ys)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc(panel.y_label)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(&e))?;
        // A curve named "… fit" is drawn thin in the colour of the curve before it (the
        // data it fits).
        let mut k = 0;
        for (i, (name, points)) in panel.curves.iter().enumerate() {
            let fit = name.ends_with("fit") && i > 0;
            if i > 0 && !fit {
                k += 1;
            }
            let colour = colours[k % colours.len()];
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    colour.stroke_width(if fit { 1 } else { 2 }),
                ))
                .map_err(|e| err(&e))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}
