//! PNG plots with plotters, one way for every figure (run, table report, compare,
//! collide, the cohesive tension figure):
//!
//! - [`axis_range`]: the range of an axis holds every finite value, with a margin;
//! - [`ticks`]: tick values and labels chosen from the range and the axis length in
//!   pixels, in SI prefixes (kPa, mm) or a power of ten in the axis label, never more
//!   labels than fit side by side (or one above the other) without overlapping;
//! - [`chart`]: a plotters chart with those ticks and the unit in each axis label;
//! - [`panels`]: panels side by side, data as markers and fits as lines (a darker shade
//!   of the data's colour), each panel's legend below its data, and a line naming the
//!   reduced scales when the scene is in reduced units.
//!
//! Text needs a TrueType font: DejaVu Sans from the system (`fonts-dejavu-core`,
//! installed by scripts/setup.sh) is registered once; without it the plot is skipped
//! with a warning rather than drawn without labels.

use crate::driver::experiment::Row;
use crate::scene::{Dim, Units};
use grainlaw_cg::invariants::{deviator, sym};
use nalgebra::Matrix3;
use plotters::coord::ranged1d::{
    KeyPointHint, KeyPointWeight, NoDefaultFormatting, Ranged, ValueFormatter,
};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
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

/// Tableau's ten colours (eight of them): distinct in print and for the common colour
/// blindnesses.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];

pub fn colour(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// The colour of a fit to data drawn in `c`: the same hue, darker, so that the pair
/// reads as one and the line stands out on the markers.
pub fn fit_colour(c: RGBColor) -> RGBColor {
    let d = |v: u8| (v as f64 * 0.6) as u8;
    RGBColor(d(c.0), d(c.1), d(c.2))
}

/// Font sizes (pixels) of tick labels, axis labels and panel titles.
pub const TICK_FONT: u32 = 13;
pub const DESC_FONT: u32 = 14;
pub const TITLE_FONT: u32 = 17;

/// The range of an axis holding every finite value, widened by `margin` of the span on
/// each side; one value (or a zero span) gets a span of its own, none gives 0..1.
pub fn axis_range(values: impl IntoIterator<Item = f64>, margin: f64) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let span = hi - lo;
    if span <= 1e-12 * hi.abs().max(lo.abs()) || span == 0.0 {
        let half = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        return (lo - half)..(hi + half);
    }
    (lo - margin * span)..(hi + margin * span)
}

/// The width in pixels of a label in DejaVu Sans at `font_px`, from above: its widest
/// glyphs (digits, 1303/2048 em) for every character.
pub fn label_width(s: &str, font_px: u32) -> u32 {
    (s.chars().count() as f64 * 0.64 * font_px as f64).ceil() as u32
}

/// The space kept free between two neighbouring labels.
pub const LABEL_GAP: u32 = 10;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Along {
    /// Labels side by side: their widths must fit the axis length.
    X,
    /// Labels one above the other: their heights must.
    Y,
}

/// The ticks of one axis: the values (in the data's units), their labels (in the
/// displayed unit), and the unit text of the axis label.
#[derive(Clone, Debug)]
pub struct Ticks {
    pub values: Vec<f64>,
    pub labels: Vec<String>,
    /// `kPa`, `10⁻³`, `10³ σ₀`, `–`, …
    pub unit: String,
    /// A label times this is the tick's value (10^e of the prefix or power shown).
    pub factor: f64,
}

impl Ticks {
    /// The room the labels take along the axis: per label its extent plus the gap, and
    /// no less than a readable pitch (a grid line every 50 px across, 40 px up).
    pub fn extent(&self, along: Along, font_px: u32) -> u32 {
        let pitch = match along {
            Along::X => (self.widest(font_px) + LABEL_GAP).max(50),
            Along::Y => (font_px + LABEL_GAP).max(40),
        };
        self.labels.len() as u32 * pitch
    }

    /// The widest label in pixels.
    pub fn widest(&self, font_px: u32) -> u32 {
        self.labels
            .iter()
            .map(|l| label_width(l, font_px))
            .max()
            .unwrap_or(0)
    }

    fn label_of(&self, v: f64) -> String {
        let k = self
            .values
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - v).abs().total_cmp(&(b.1 - v).abs()))
            .map(|(k, _)| k);
        k.map(|k| self.labels[k].clone()).unwrap_or_default()
    }
}

/// SI prefixes from quecto to quetta, by the exponent / 3 + 10.
const PREFIXES: [&str; 21] = [
    "q", "r", "y", "z", "a", "f", "p", "n", "µ", "m", "", "k", "M", "G", "T", "P", "E", "Z", "Y",
    "R", "Q",
];

fn superscript(n: i32) -> String {
    let digits = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s: String = n
        .unsigned_abs()
        .to_string()
        .chars()
        .map(|c| digits[c.to_digit(10).unwrap_or(0) as usize])
        .collect();
    if n < 0 {
        s.insert(0, '⁻');
    }
    s
}

/// The power of ten the labels are shown in, and the unit text of the axis. SI
/// dimensions (but kg and K) take an SI prefix (labels from 1 to 999 of the prefixed
/// unit); others a power of ten, a multiple of 3, only when the largest magnitude is
/// outside [0.01, 10⁴), where plain decimals would be long.
fn display_unit(m: f64, dim: Dim, units: &Units) -> (i32, String) {
    let eng = if m > 0.0 && m.is_finite() {
        3 * (m.log10() / 3.0).floor() as i32
    } else {
        0
    };
    let symbol = units.symbol(dim);
    let prefixed = units.is_si() && !matches!(dim, Dim::One | Dim::Mass | Dim::Temperature);
    if prefixed && (-30..=30).contains(&eng) {
        let p = PREFIXES[(eng / 3 + 10) as usize];
        return (eng, format!("{p}{symbol}"));
    }
    let e = if prefixed || !(1e-2..1e4).contains(&m) {
        eng
    } else {
        0
    };
    let unit = match (e, symbol) {
        (0, "") => "–".to_string(),
        (0, s) => s.to_string(),
        (e, "") => format!("10{}", superscript(e)),
        (e, s) => format!("10{} {s}", superscript(e)),
    };
    (e, unit)
}

/// Tick values and labels of an axis over `range` (in the data's units) of `axis_px`
/// pixels: the smallest step of 1, 2 or 5 × 10ᵏ (in the displayed unit) whose labels
/// fit without overlapping, labels with the decimals the step needs (so they are
/// distinct), at least two ticks where the range allows.
pub fn ticks(range: Range<f64>, dim: Dim, units: &Units, axis_px: u32, along: Along) -> Ticks {
    let (lo, hi) = (range.start.min(range.end), range.start.max(range.end));
    let m = lo.abs().max(hi.abs());
    let (e, unit) = display_unit(m, dim, units);
    let f = 10f64.powi(e);
    let (a, b) = (lo / f, hi / f);
    let span = (b - a).max(f64::MIN_POSITIVE);
    let mut k = span.log10().floor() as i32 - 2;
    let mut last = None;
    for _ in 0..40 {
        for d in [1.0, 2.0, 5.0] {
            let step = d * 10f64.powi(k);
            let first = (a / step).ceil() as i64;
            let last_i = (b / step).floor() as i64;
            if last_i - first > 200 {
                continue;
            }
            let decimals = (-k).max(0) as usize;
            let mut values = Vec::new();
            let mut labels = Vec::new();
            for i in first..=last_i {
                let v = i as f64 * step;
                let mut l = format!("{v:.decimals$}");
                if l.contains('.') {
                    l = l.trim_end_matches('0').trim_end_matches('.').to_string();
                }
                if l == "-0" {
                    l = "0".into();
                }
                values.push(v * f);
                labels.push(l);
            }
            let t = Ticks {
                values,
                labels,
                unit: unit.clone(),
                factor: f,
            };
            let fits = t.extent(along, TICK_FONT) <= axis_px;
            if fits && t.values.len() >= 2 {
                return t;
            }
            if fits {
                last.get_or_insert(t);
            }
        }
        k += 1;
    }
    last.unwrap_or(Ticks {
        values: Vec::new(),
        labels: Vec::new(),
        unit,
        factor: f,
    })
}

/// A linear f64 axis whose grid lines and labels are the given ticks.
#[derive(Clone)]
pub struct TickedAxis {
    inner: RangedCoordf64,
    range: Range<f64>,
    ticks: Ticks,
}

impl Ranged for TickedAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        // Grid lines and labels only at the ticks: no light (minor) lines.
        if hint.max_num_points() == 0 || !matches!(hint.weight(), KeyPointWeight::Bold) {
            return Vec::new();
        }
        self.ticks.values.clone()
    }
    fn range(&self) -> Range<f64> {
        self.range.clone()
    }
}

impl ValueFormatter<f64> for TickedAxis {
    fn format_ext(&self, v: &f64) -> String {
        self.ticks.label_of(*v)
    }
}

/// One axis of a chart: the quantity's name and what it measures.
#[derive(Clone, Debug)]
pub struct Axis {
    pub name: String,
    pub dim: Dim,
}

impl Axis {
    pub fn new(name: impl Into<String>, dim: Dim) -> Axis {
        Axis {
            name: name.into(),
            dim,
        }
    }
}

pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
pub type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<TickedAxis, TickedAxis>>;

const X_AREA: u32 = 24 + TICK_FONT + DESC_FONT;
const MARGIN: u32 = 10;

/// The one layout of every chart: title (none if empty), margins, label areas.
fn builder<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    y_area: u32,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    if !title.is_empty() {
        b.caption(title, ("sans-serif", TITLE_FONT));
    }
    b.margin(MARGIN)
        .margin_right(2 * MARGIN)
        .x_label_area_size(X_AREA)
        .y_label_area_size(y_area);
    b
}

/// The plotting area in pixels of a chart on `area` with the given label areas.
fn plot_size(area: &Area, title: &str, y_area: u32) -> Result<(u32, u32), String> {
    let c = builder(area, title, y_area)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(|e| e.to_string())?;
    Ok(c.plotting_area().dim_in_pixel())
}

/// Widen `r` about its centre to `span`.
fn widen(r: &Range<f64>, span: f64) -> Range<f64> {
    let c = 0.5 * (r.start + r.end);
    (c - 0.5 * span)..(c + 0.5 * span)
}

/// A chart on `area` over the ranges (x, y) with [`ticks`] on both axes and the units in the
/// axis labels; `equal` makes one unit as long on both axes (polar plots).
pub fn chart<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    x: &Axis,
    y: &Axis,
    (mut xs, mut ys): (Range<f64>, Range<f64>),
    units: &Units,
    equal: bool,
) -> Result<Chart<'a, 'b>, String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let y_area_of = |t: &Ticks| t.widest(TICK_FONT) + 14 + DESC_FONT + 12;
    let (_, h) = plot_size(area, title, 60)?;
    let mut yt = ticks(ys.clone(), y.dim, units, h, Along::Y);
    let mut y_area = y_area_of(&yt);
    let (mut w, _) = plot_size(area, title, y_area)?;
    if equal {
        let (sx, sy) = (
            (xs.end - xs.start) / w as f64,
            (ys.end - ys.start) / h as f64,
        );
        if sx < sy {
            xs = widen(&xs, sy * w as f64);
        } else {
            ys = widen(&ys, sx * h as f64);
            yt = ticks(ys.clone(), y.dim, units, h, Along::Y);
            y_area = y_area_of(&yt);
            w = plot_size(area, title, y_area)?.0;
            xs = widen(&xs, (ys.end - ys.start) / h as f64 * w as f64);
        }
    }
    let xt = ticks(xs.clone(), x.dim, units, w, Along::X);
    let label = |a: &Axis, t: &Ticks| format!("{} ({})", a.name, t.unit);
    let (x_desc, y_desc) = (label(x, &xt), label(y, &yt));
    let (nx, ny) = (xt.values.len(), yt.values.len());
    let xa = TickedAxis {
        inner: (xs.clone()).into(),
        range: xs,
        ticks: xt,
    };
    let ya = TickedAxis {
        inner: (ys.clone()).into(),
        range: ys,
        ticks: yt,
    };
    let mut chart = builder(area, title, y_area)
        .build_cartesian_2d(xa, ya)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_labels(nx)
        .y_labels(ny)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", TICK_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .bold_line_style(RGBColor(225, 225, 225))
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| err(&e))?;
    Ok(chart)
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Measured points: markers in the next colour.
    Data,
    /// A fitted curve: a line in the darker shade of the data before it.
    Fit,
}

pub struct Series {
    pub name: String,
    pub kind: Kind,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn data(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            kind: Kind::Data,
            points,
        }
    }
    pub fn fit(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            kind: Kind::Fit,
            points,
        }
    }
}

/// One panel: a title, the two axes and the series.
pub struct Panel {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    /// Values each axis range must hold besides the data (e.g. 0, the start of a path).
    pub include_x: Vec<f64>,
    pub include_y: Vec<f64>,
}

/// A legend entry: its text, colour and whether it is a marker or a line.
pub struct Entry {
    pub name: String,
    pub colour: RGBColor,
    pub kind: Kind,
}

const ENTRY_H: u32 = 20;

/// Legend entries in columns of equal width inside `width`: (columns, rows, column width).
fn legend_grid(entries: &[Entry], width: u32) -> (u32, u32, u32) {
    let w = entries
        .iter()
        .map(|e| label_width(&e.name, TICK_FONT) + 40)
        .max()
        .unwrap_or(0)
        .max(1);
    let cols = (width / w).clamp(1, entries.len().max(1) as u32);
    let rows = (entries.len() as u32).div_ceil(cols);
    (cols, rows, width / cols)
}

/// The height a legend takes in `width`.
pub fn legend_height(entries: &[Entry], width: u32) -> u32 {
    if entries.is_empty() {
        return 0;
    }
    legend_grid(entries, width).1 * ENTRY_H + 12
}

/// Draws the entries in rows and columns, markers as a dot, fits as a line.
pub fn legend(area: &Area, entries: &[Entry], left: i32) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let (w, _) = area.dim_in_pixel();
    let (cols, _, cw) = legend_grid(entries, w.saturating_sub(left as u32));
    for (k, e) in entries.iter().enumerate() {
        let (c, r) = (k as u32 % cols, k as u32 / cols);
        let x = left + (c * cw) as i32;
        let y = 6 + (r * ENTRY_H) as i32;
        match e.kind {
            Kind::Data => area
                .draw(&Circle::new((x + 12, y + 8), 4, e.colour.filled()))
                .map_err(|er| err(&er))?,
            Kind::Fit => area
                .draw(&PathElement::new(
                    vec![(x, y + 8), (x + 24, y + 8)],
                    e.colour.stroke_width(2),
                ))
                .map_err(|er| err(&er))?,
        }
        area.draw(&Text::new(
            e.name.clone(),
            (x + 30, y + 1),
            ("sans-serif", TICK_FONT),
        ))
        .map_err(|er| err(&er))?;
    }
    Ok(())
}

/// Text on an area at a pixel position.
pub fn text(area: &Area, s: &str, x: i32, y: i32, size: u32) -> Result<(), String> {
    area.draw(&Text::new(s.to_string(), (x, y), ("sans-serif", size)))
        .map_err(|e| e.to_string())
}

/// Draws one series on a chart in its colour; markers smaller when there are many.
pub fn draw_series(chart: &mut Chart, s: &Series, c: RGBColor) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let finite = s
        .points
        .iter()
        .copied()
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    match s.kind {
        Kind::Data => {
            let r = if s.points.len() > 80 { 2 } else { 3 };
            chart
                .draw_series(finite.map(|p| Circle::new(p, r, c.filled())))
                .map_err(|e| err(&e))?;
        }
        Kind::Fit => {
            chart
                .draw_series(LineSeries::new(finite, c.stroke_width(2)))
                .map_err(|e| err(&e))?;
        }
    }
    Ok(())
}

const PANEL_W: u32 = 520;
const CHART_H: u32 = 400;

/// Draws the panels side by side into a PNG, each legend below its chart and, in
/// reduced units, a line naming the scales at the bottom.
pub fn panels(path: &Path, panels: &[Panel], units: &Units) -> Result<(), String> {
    font()?;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    // Colours: each data series the next palette colour, a fit the shade of its data.
    let styled: Vec<Vec<(RGBColor, &Series)>> = panels
        .iter()
        .map(|p| {
            let mut k = 0;
            let mut last = colour(0);
            p.series
                .iter()
                .map(|s| match s.kind {
                    Kind::Data => {
                        last = colour(k);
                        k += 1;
                        (last, s)
                    }
                    Kind::Fit => (fit_colour(last), s),
                })
                .collect()
        })
        .collect();
    let entries: Vec<Vec<Entry>> = styled
        .iter()
        .map(|p| {
            p.iter()
                .map(|(c, s)| Entry {
                    name: s.name.clone(),
                    colour: *c,
                    kind: s.kind,
                })
                .collect()
        })
        .collect();
    let legend_h = entries
        .iter()
        .map(|e| legend_height(e, PANEL_W - 20))
        .max()
        .unwrap_or(0);
    let dims: Vec<Dim> = panels.iter().flat_map(|p| [p.x.dim, p.y.dim]).collect();
    let note = units.note(&dims);
    let note_h = if note.is_some() { 26 } else { 0 };
    let width = PANEL_W * panels.len() as u32;
    let root = BitMapBackend::new(path, (width, CHART_H + legend_h + note_h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    for (k, (panel, series)) in panels.iter().zip(&styled).enumerate() {
        let x0 = k as u32 * PANEL_W;
        let area = root.clone().shrink((x0, 0), (PANEL_W, CHART_H));
        let xs = axis_range(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0))
                .chain(panel.include_x.iter().copied()),
            0.04,
        );
        let ys = axis_range(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .chain(panel.include_y.iter().copied()),
            0.05,
        );
        let mut plot = chart(
            &area,
            &panel.title,
            &panel.x,
            &panel.y,
            (xs, ys),
            units,
            false,
        )
        .map_err(|e| err(&e))?;
        for (c, s) in series {
            draw_series(&mut plot, s, *c).map_err(|e| err(&e))?;
        }
        let below = root
            .clone()
            .shrink((x0 + 10, CHART_H), (PANEL_W - 20, legend_h));
        legend(&below, &entries[k], 0).map_err(|e| err(&e))?;
    }
    if let Some(n) = note {
        let strip = root
            .clone()
            .shrink((0, CHART_H + legend_h), (width, note_h));
        text(&strip, &n, 12, 4, TICK_FONT).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// `plot.png` of `grainlaw run`: the stress path q(p) from the prepared state, the
/// stress ratio and the signed fabric anisotropy against the deviatoric strain from
/// the prepared state, one marker per output row.
pub fn run_series(path: &Path, rows: &[Row], units: &Units) -> Result<(), String> {
    // The whole path: the prepared state (the last row of stage 0), then the tests.
    let start = rows.iter().rposition(|r| r.stage == 0);
    let tests: Vec<&Row> = rows[start.unwrap_or(0)..].iter().collect();
    let prepared = start.map_or(Matrix3::zeros(), |k| rows[k].strain);
    let xs: Vec<f64> = tests
        .iter()
        .map(|r| {
            let e = deviator(&sym(&(r.strain - prepared)));
            (2.0 / 3.0 * e.component_mul(&e).sum()).sqrt()
        })
        .collect();
    let pts = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
        tests.iter().zip(&xs).map(|(r, &x)| (x, f(r))).collect()
    };
    let strain = || Axis::new("deviatoric strain from the prepared state", Dim::One);
    panels(
        path,
        &[
            Panel {
                title: "stress path".into(),
                x: Axis::new("mean stress p", Dim::Stress),
                y: Axis::new("deviatoric stress q", Dim::Stress),
                series: vec![Series::data(
                    "DEM: q(p), every output row",
                    tests.iter().map(|r| (r.tensors.p, r.tensors.q)).collect(),
                )],
                include_x: vec![],
                include_y: vec![0.0],
            },
            Panel {
                title: "stress ratio".into(),
                x: strain(),
                y: Axis::new("q/p", Dim::One),
                series: vec![Series::data("DEM", pts(&|r| r.tensors.stress_ratio))],
                include_x: vec![0.0],
                include_y: vec![0.0],
            },
            Panel {
                title: "fabric".into(),
                x: strain(),
                y: Axis::new("signed deviatoric fabric", Dim::One),
                series: vec![Series::data("DEM", pts(&|r| r.tensors.anisotropy))],
                include_x: vec![0.0],
                include_y: vec![],
            },
        ],
        units,
    )
}
