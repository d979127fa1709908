//! `pareto.png`: error against cost, both as log₁₀ (the shared chart of `outputs::plot`
//! is linear, so the logarithms are what it draws), one colour per knob, the default
//! setting ringed in black. Three panels: the q/p error the tolerance tests
//! ((|Δ| + s)/Q*, the larger of peak and residual) against core-seconds; its
//! discretisation part |Δ|/Q* alone; and the binary collisions' errors against
//! particle-steps with the second-order line error ∝ dt² ∝ cost⁻² through the finest
//! step. Legends below the panels.

use super::analysis::{Analysis, Line, Point};
use crate::outputs::plot::{self, Axis, Entry, Kind};
use crate::scene::{Dim, Units};
use plotters::prelude::*;
use std::path::Path;

const PANEL_W: u32 = 520;
const CHART_H: u32 = 420;

/// One drawn set: a name, a colour, its (x, y) in log₁₀, which point is the default,
/// and whether its points are joined (a knob's values in order).
struct Set {
    name: String,
    colour: RGBColor,
    points: Vec<(f64, f64)>,
    default: Option<(f64, f64)>,
    joined: bool,
}

fn log_point(x: f64, y: f64) -> Option<(f64, f64)> {
    (x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite()).then(|| (x.log10(), y.log10()))
}

fn knob_sets(a: &Analysis, y: fn(&Point) -> f64) -> Vec<Set> {
    a.curves
        .iter()
        .enumerate()
        .map(|(k, (name, points))| {
            let xy = |p: &Point| log_point(p.cost.core_s, y(p));
            Set {
                name: name.clone(),
                colour: plot::colour(k),
                points: points.iter().filter_map(xy).collect(),
                default: points.iter().find(|p| p.is_default).and_then(xy),
                // A combination is a grid: its points are not one line.
                joined: !name.contains('+'),
            }
        })
        .collect()
}

fn collision_sets(a: &Analysis, default_n: f64) -> Vec<Set> {
    ["collision_restitution", "collision_duration"]
        .iter()
        .enumerate()
        .map(|(k, q)| {
            let lines: Vec<&Line> = a.lines.iter().filter(|l| l.quantity == *q).collect();
            let xy = |l: &Line| {
                log_point(
                    l.cost.particle_steps,
                    l.discretisation_error.abs() / l.reference.abs(),
                )
            };
            Set {
                name: q.replace('_', " "),
                colour: plot::colour(k + 4),
                points: lines.iter().filter_map(|l| xy(l)).collect(),
                default: lines
                    .iter()
                    .find(|l| l.setting.steps_per_contact == default_n)
                    .and_then(|l| xy(l)),
                joined: true,
            }
        })
        .collect()
}

struct PanelSpec<'a> {
    title: &'a str,
    x: &'a str,
    y: &'a str,
    sets: Vec<Set>,
    /// Horizontal lines (log₁₀ value, name).
    levels: Vec<(f64, String)>,
    /// A fitted line (points, name), drawn in the darker shade.
    fit: Option<(Vec<(f64, f64)>, String)>,
}

fn draw(root: &plot::Area, k: u32, spec: &PanelSpec, legend_h: u32) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let area = root.clone().shrink((k * PANEL_W, 0), (PANEL_W, CHART_H));
    let all = || spec.sets.iter().flat_map(|s| s.points.iter().copied());
    let fit_pts = || spec.fit.iter().flat_map(|f| f.0.iter().copied());
    let xs = plot::axis_range(all().chain(fit_pts()).map(|p| p.0), 0.06);
    let ys = plot::axis_range(
        all()
            .chain(fit_pts())
            .map(|p| p.1)
            .chain(spec.levels.iter().map(|l| l.0)),
        0.08,
    );
    let mut chart = plot::chart(
        &area,
        spec.title,
        &Axis::new(spec.x, Dim::One),
        &Axis::new(spec.y, Dim::One),
        (xs, ys),
        &Units::Si,
        false,
    )?;
    for (y, name) in &spec.levels {
        let (x0, x1) = (chart.x_range().start, chart.x_range().end);
        chart
            .draw_series(DashedLineSeries::new(
                [(x0, *y), (x1, *y)],
                6,
                4,
                GREY.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        // Each level named on the chart, at its left end just below the line.
        chart
            .draw_series(std::iter::once(Text::new(
                name.clone(),
                (x0 + 0.01 * (x1 - x0), *y),
                ("sans-serif", plot::TICK_FONT).into_font().color(&GREY),
            )))
            .map_err(|e| err(&e))?;
    }
    for s in &spec.sets {
        if s.joined && s.points.len() > 1 {
            let mut pts = s.points.clone();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(pts, s.colour.mix(0.5).stroke_width(1)))
                .map_err(|e| err(&e))?;
        }
        chart
            .draw_series(
                s.points
                    .iter()
                    .map(|&p| Circle::new(p, 4, s.colour.filled())),
            )
            .map_err(|e| err(&e))?;
        if let Some(d) = s.default {
            chart
                .draw_series(std::iter::once(Circle::new(d, 8, BLACK.stroke_width(2))))
                .map_err(|e| err(&e))?;
        }
    }
    if let Some((pts, _)) = &spec.fit {
        chart
            .draw_series(LineSeries::new(pts.clone(), fit().stroke_width(2)))
            .map_err(|e| err(&e))?;
    }
    let below = root
        .clone()
        .shrink((k * PANEL_W + 10, CHART_H), (PANEL_W - 20, legend_h));
    plot::legend(&below, &entries(spec), 0)
}

const GREY: RGBColor = RGBColor(120, 120, 120);
/// The fitted line's colour: the darker shade of the restitution's (the data it is
/// drawn through).
fn fit() -> RGBColor {
    plot::fit_colour(plot::colour(4))
}

/// A panel's legend: the levels, the sets, the fit, the default's ring.
fn entries(spec: &PanelSpec) -> Vec<Entry> {
    let mut e: Vec<Entry> = Vec::new();
    if !spec.levels.is_empty() {
        e.push(Entry {
            name: "dashed: error levels, named on the chart".into(),
            colour: GREY,
            kind: Kind::Fit,
        });
    }
    for s in &spec.sets {
        e.push(Entry {
            name: if s.points.is_empty() {
                format!("{}: no error to draw (0)", s.name)
            } else {
                s.name.clone()
            },
            colour: s.colour,
            kind: Kind::Data,
        });
    }
    if let Some((_, name)) = &spec.fit {
        e.push(Entry {
            name: name.clone(),
            colour: fit(),
            kind: Kind::Fit,
        });
    }
    e.push(Entry {
        name: "black ring: the default setting".into(),
        colour: BLACK,
        kind: Kind::Data,
    });
    e
}

/// Draws `pareto.png`; `tolerance` is drawn as a level on the q/p panels.
pub fn report(a: &Analysis, default_n: f64, tolerance: f64, path: &Path) -> Result<(), String> {
    plot::font()?;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let levels = |extra: bool| {
        let mut v = vec![(
            tolerance.log10(),
            format!("--tolerance {} %", 100.0 * tolerance),
        )];
        if extra {
            for t in [0.01, 0.05] {
                if t != tolerance {
                    v.push((f64::log10(t), format!("{} %", 100.0 * t)));
                }
            }
        }
        v
    };
    let collisions = collision_sets(a, default_n);
    // Second order: error ∝ dt² and cost ∝ 1/dt, so error ∝ cost⁻² (slope −2 in
    // log–log), through the restitution at the finest step.
    let fit = collisions[0]
        .points
        .iter()
        .copied()
        .max_by(|p, q| p.0.total_cmp(&q.0))
        .map(|(x1, y1)| {
            let x0 = collisions[0]
                .points
                .iter()
                .map(|p| p.0)
                .fold(f64::INFINITY, f64::min);
            (
                vec![(x0, y1 + 2.0 * (x1 - x0)), (x1, y1)],
                "second order: error ∝ dt² ∝ cost⁻²".to_string(),
            )
        });
    let panels = [
        PanelSpec {
            title: "q/p: (|discretisation| + statistical) / reference",
            x: "log₁₀ core-seconds (all seeds)",
            y: "log₁₀ relative error of q/p",
            sets: knob_sets(a, |p| p.qp_error),
            levels: levels(true),
            fit: None,
        },
        PanelSpec {
            title: "q/p: discretisation error alone",
            x: "log₁₀ core-seconds (all seeds)",
            y: "log₁₀ |mean − reference| / reference",
            sets: knob_sets(a, |p| p.qp_discretisation),
            levels: levels(false),
            fit: None,
        },
        PanelSpec {
            title: "binary collision against the closed form",
            x: "log₁₀ particle-steps (all onset phases)",
            y: "log₁₀ |mean − reference| / reference",
            sets: collisions,
            levels: Vec::new(),
            fit,
        },
    ];
    let legend_h = panels
        .iter()
        .map(|p| plot::legend_height(&entries(p), PANEL_W - 20))
        .max()
        .unwrap_or(0);
    let width = PANEL_W * panels.len() as u32;
    let root = BitMapBackend::new(path, (width, CHART_H + legend_h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    for (k, p) in panels.iter().enumerate() {
        draw(&root, k as u32, p, legend_h).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}
