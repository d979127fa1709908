//! `compare.png`: per path, stress ratio, volume fraction, coordination and
//! contact-normal anisotropy against the common strain axis (one colour per variant,
//! the band ± one standard error over the seeds), the legend beside the panels, and one
//! polar plot per variant of the contact-normal density at the peak of q/p and at the
//! end of the path.
//!
//! Bands and polar panels are drawn here on `plot::chart` (the shared ticks, ranges
//! and unit labels), with the palette and legend helpers of `outputs::plot`.

use super::file::CompareFile;
use super::stats::{
    bin_angle, second_order_density, Analysis, Stat, VariantPath, CONTACT_ANISOTROPY, COORDINATION,
    COORDINATION_CORRECTED, PHI, STRESS_RATIO,
};
use crate::driver::control::stage_control;
use crate::outputs::plot::{self, Axis};
use crate::scene::{Dim, Units};
use crate::studies::table::path_name;
use grainlaw_cg::invariants::COMPONENTS;
use nalgebra::Matrix3;
use plotters::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

const PANEL_W: u32 = 430;
const PANEL_H: u32 = 360;
const LEGEND_W: u32 = 330;
const POLAR: u32 = 340;

use plot::Area;

fn colour(v: usize) -> RGBColor {
    plot::colour(v)
}

/// One curve of one variant: (x, mean, sem) with finite mean.
fn points(grid: &[f64], stats: &[Stat]) -> Vec<(f64, f64, f64)> {
    grid.iter()
        .zip(stats)
        .filter(|(_, s)| s.mean.is_finite())
        .map(|(&x, s)| (x, s.mean, if s.sem.is_finite() { s.sem } else { 0.0 }))
        .collect()
}

struct CurvePanel<'a> {
    title: String,
    x_label: &'a str,
    y_label: &'a str,
    y_dim: Dim,
    /// Series indices drawn: the first solid, a second dashed.
    series: &'a [usize],
}

fn draw_curves(
    area: &Area,
    panel: &CurvePanel,
    grid: &[f64],
    variants: &[VariantPath],
    units: &Units,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for vp in variants {
        for &k in panel.series {
            for (_, m, s) in points(grid, &vp.curves[k]) {
                lo = lo.min(m - s);
                hi = hi.max(m + s);
            }
        }
    }
    let ys = plot::axis_range([lo, hi], 0.06);
    let x_end = grid.last().copied().unwrap_or(1.0);
    // The whole path: from the prepared state to the strain end.
    let xs = 0.0..x_end;
    let mut chart = plot::chart(
        area,
        &panel.title,
        &Axis::new(panel.x_label, Dim::One),
        &Axis::new(panel.y_label, panel.y_dim),
        (xs, ys),
        units,
        false,
    )?;
    for (v, vp) in variants.iter().enumerate() {
        let c = colour(v);
        for (j, &k) in panel.series.iter().enumerate() {
            let pts = points(grid, &vp.curves[k]);
            let mut band: Vec<(f64, f64)> = pts.iter().map(|&(x, m, s)| (x, m + s)).collect();
            band.extend(pts.iter().rev().map(|&(x, m, s)| (x, m - s)));
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.22).filled())))
                .map_err(|e| err(&e))?;
            let line = pts.iter().map(|&(x, m, _)| (x, m));
            if j == 0 {
                chart
                    .draw_series(LineSeries::new(line, c.stroke_width(2)))
                    .map_err(|e| err(&e))?;
            } else {
                chart
                    .draw_series(DashedLineSeries::new(line, 7, 5, c.stroke_width(2)))
                    .map_err(|e| err(&e))?;
            }
        }
    }
    Ok(())
}

/// The polar panel of one variant: density of contact normals in the x–z plane.
fn draw_polar(area: &Area, title: &str, vp: &VariantPath, c: RGBColor) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let density = |azz: f64, t: f64| second_order_density(azz, t).max(0.0);
    let mut r_max: f64 = 1.0;
    for k in 0..=90 {
        let t = k as f64 / 90.0 * FRAC_PI_2;
        for a in [&vp.peak_azz, &vp.end_azz] {
            if a.mean.is_finite() {
                r_max = r_max.max(density(a.mean + a.sem.abs().min(1.0), t));
            }
        }
    }
    for h in &vp.end_histogram {
        if h.mean.is_finite() {
            r_max = r_max.max(h.mean + h.sem.max(0.0));
        }
    }
    let r = r_max * 1.08;
    text(area, title, 54, 6, 15)?;
    let inner = area.margin(26, 8, 8, 8);
    // Equal scales on both axes, so that the isotropic density is a circle.
    let mut chart = plot::chart(
        &inner,
        "",
        &Axis::new("x: density × sin θ", Dim::One),
        &Axis::new("z: density × cos θ", Dim::One),
        (-r..r, -r..r),
        &Units::Si,
        true,
    )?;
    let ring = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=180)
            .map(|k| {
                let t = k as f64 / 180.0 * 2.0 * PI;
                let rr = f(t);
                (rr * t.sin(), rr * t.cos())
            })
            .collect()
    };
    // The isotropic density, for reference.
    chart
        .draw_series(DashedLineSeries::new(
            ring(&|_| 1.0),
            3,
            4,
            RGBColor(150, 150, 150).stroke_width(1),
        ))
        .map_err(|e| err(&e))?;
    let end = &vp.end_azz;
    if end.mean.is_finite() {
        let s = if end.sem.is_finite() { end.sem } else { 0.0 };
        // The band of the end curve: a_zz ± its standard error, quad by quad.
        let quads: Vec<Polygon<(f64, f64)>> = (0..180)
            .map(|k| {
                let t0 = k as f64 / 180.0 * 2.0 * PI;
                let t1 = (k + 1) as f64 / 180.0 * 2.0 * PI;
                let p = |t: f64, a: f64| {
                    let rr = density(a, t);
                    (rr * t.sin(), rr * t.cos())
                };
                Polygon::new(
                    vec![
                        p(t0, end.mean - s),
                        p(t1, end.mean - s),
                        p(t1, end.mean + s),
                        p(t0, end.mean + s),
                    ],
                    c.mix(0.25).filled(),
                )
            })
            .collect();
        chart.draw_series(quads).map_err(|e| err(&e))?;
        chart
            .draw_series(LineSeries::new(
                ring(&|t| density(end.mean, t)),
                c.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
    }
    let peak = &vp.peak_azz;
    if peak.mean.is_finite() {
        chart
            .draw_series(DashedLineSeries::new(
                ring(&|t| density(peak.mean, t)),
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
    }
    // The measured density at the end, mirrored into the four quadrants, with its error.
    for (b, h) in vp.end_histogram.iter().enumerate() {
        if !h.mean.is_finite() {
            continue;
        }
        let t = bin_angle(b);
        let s = if h.sem.is_finite() { h.sem } else { 0.0 };
        for (sx, sz) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
            let at = |rr: f64| (sx * rr * t.sin(), sz * rr * t.cos());
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![at(h.mean - s), at(h.mean + s)],
                    c.stroke_width(1),
                )))
                .map_err(|e| err(&e))?;
            chart
                .draw_series(std::iter::once(Circle::new(at(h.mean), 3, c.filled())))
                .map_err(|e| err(&e))?;
        }
    }
    Ok(())
}

fn text(area: &Area, s: &str, x: i32, y: i32, size: u32) -> Result<(), String> {
    plot::text(area, s, x, y, size)
}

fn legend(area: &Area, file: &CompareFile) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let mut y = 28;
    text(area, "variants", 12, y - 14, 16)?;
    for (v, var) in file.variants.iter().enumerate() {
        y += 22;
        area.draw(&PathElement::new(
            vec![(12, y + 7), (40, y + 7)],
            colour(v).stroke_width(3),
        ))
        .map_err(|e| err(&e))?;
        text(
            area,
            &format!("{} ({} preparation)", var.name, var.preparation.label()),
            48,
            y,
            14,
        )?;
    }
    y += 34;
    for line in [
        format!("bands: ± 1 standard error over {} seeds", file.seeds),
        "coordination: solid with rattlers,".into(),
        "  dashed without".into(),
        "polar panels (x–z plane, 1 = isotropic):".into(),
        "  solid ± band: at the end, second order".into(),
        "  dots ± bars: measured at the end".into(),
        "  black dashed: at the peak of q/p".into(),
        "  grey dashed: isotropic".into(),
    ] {
        text(area, &line, 12, y, 13)?;
        y += 19;
    }
    Ok(())
}

/// The label of a path's driving strain.
fn strain_label(stage: &crate::scene::Stage) -> String {
    let c = stage_control(stage, stage.rate, &Matrix3::zeros(), 1.0);
    match c.drive {
        Some(k) => format!("strain |Δε_{}| from the prepared state", COMPONENTS[k]),
        None => "deviatoric strain from the prepared state".into(),
    }
}

pub fn report(file: &CompareFile, a: &Analysis, path: &Path) -> Result<(), String> {
    plot::font()?;
    let n = file.variants.len() as u32;
    let width = 4 * PANEL_W + LEGEND_W;
    let polar_cols = (width / POLAR).max(1);
    let polar_rows = n.div_ceil(polar_cols);
    let block = PANEL_H + polar_rows * POLAR;
    let height = block * file.paths.len() as u32;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    for (p, stage) in file.paths.iter().enumerate() {
        let name = path_name(stage);
        let top = p as u32 * block;
        let x_label = strain_label(stage);
        let panels = [
            CurvePanel {
                title: format!("{name}: stress ratio"),
                x_label: &x_label,
                y_label: "q/p",
                y_dim: Dim::One,
                series: &[STRESS_RATIO],
            },
            CurvePanel {
                title: format!("{name}: volume fraction"),
                x_label: &x_label,
                y_label: "φ",
                y_dim: Dim::One,
                series: &[PHI],
            },
            CurvePanel {
                title: format!("{name}: coordination"),
                x_label: &x_label,
                y_label: "contacts per particle",
                y_dim: Dim::One,
                series: &[COORDINATION, COORDINATION_CORRECTED],
            },
            CurvePanel {
                title: format!("{name}: contact-normal anisotropy"),
                x_label: &x_label,
                y_label: "a_c",
                y_dim: Dim::One,
                series: &[CONTACT_ANISOTROPY],
            },
        ];
        for (k, panel) in panels.iter().enumerate() {
            let area = root
                .clone()
                .shrink((k as u32 * PANEL_W, top), (PANEL_W, PANEL_H));
            draw_curves(&area, panel, &a.grids[p], &a.paths[p], &file.base.units)
                .map_err(|e| err(&e))?;
        }
        let area = root.clone().shrink((4 * PANEL_W, top), (LEGEND_W, PANEL_H));
        legend(&area, file).map_err(|e| err(&e))?;
        for (v, var) in file.variants.iter().enumerate() {
            let (row, col) = (v as u32 / polar_cols, v as u32 % polar_cols);
            let area = root
                .clone()
                .shrink((col * POLAR, top + PANEL_H + row * POLAR), (POLAR, POLAR));
            draw_polar(
                &area,
                &format!("{}: contact normals, {name}", var.name),
                &a.paths[p][v],
                colour(v),
            )
            .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))
}
