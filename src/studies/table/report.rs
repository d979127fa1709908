//! `report.png`: the states (markers) and their fits (lines), in the sweep's units.

use super::analysis::{curves, isotropic, moduli, Analysis};
use super::runner::StateResult;
use super::sweep::{path_name, SweepScene};
use crate::analysis::fit::Fit;
use crate::outputs::plot;
use crate::scene::Dim;
use std::path::Path;

pub fn report(
    path: &Path,
    params: &Analysis,
    results: &[StateResult],
    sweep: &SweepScene,
) -> Result<(), String> {
    let (phi, p, cstar) = isotropic(results);
    let (phi, p) = (&phi[..], &p[..]);
    let model_curve = |f: &Option<Fit>, xs: &[f64]| -> Vec<(f64, f64)> {
        match f {
            Some(f) => {
                let (a, b) = f.x_range;
                (0..=50)
                    .map(|i| {
                        let x = a + (b - a) * i as f64 / 50.0;
                        (x, f.model.eval(x, &f.params))
                    })
                    .collect()
            }
            None => xs.iter().map(|_| (f64::NAN, f64::NAN)).collect(),
        }
    };
    let points = |xs: &[f64], ys: &[f64]| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = xs.iter().copied().zip(ys.iter().copied()).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    use plot::{Axis, Panel, Series};
    let phi_axis = || Axis::new("volume fraction φ", Dim::One);
    let mut panels = vec![
        Panel {
            title: "p(φ): states and jamming fit".into(),
            x: phi_axis(),
            y: Axis::new("mean stress p", Dim::Stress),
            series: vec![
                Series::data("DEM states", points(phi, p)),
                Series::fit("jamming fit", model_curve(&params.pressure_fit, phi)),
            ],
            include_x: vec![],
            include_y: vec![0.0],
        },
        Panel {
            title: "C*(φ): states and fit".into(),
            x: phi_axis(),
            y: Axis::new("coordination C* without rattlers", Dim::One),
            series: vec![
                Series::data("DEM states", points(phi, &cstar)),
                Series::fit("fit", model_curve(&params.coordination_fit, phi)),
            ],
            include_x: vec![],
            include_y: vec![],
        },
    ];
    if let Some((k, g)) = moduli(results) {
        panels.push(Panel {
            title: "probed moduli and power laws".into(),
            x: Axis::new("mean stress p", Dim::Stress),
            y: Axis::new("modulus K, G", Dim::Stress),
            series: vec![
                Series::data("K (probe)", points(p, &k)),
                Series::fit("K fit", model_curve(&params.bulk_modulus_fit, p)),
                Series::data("G (probe)", points(p, &g)),
                Series::fit("G fit", model_curve(&params.shear_modulus_fit, p)),
            ],
            include_x: vec![0.0],
            include_y: vec![0.0],
        });
    }
    if let Some(stage) = sweep.sweep.paths.first() {
        let mut lines = Vec::new();
        let first_path = params.paths.iter().step_by(sweep.sweep.paths.len());
        for (r, s) in results.iter().zip(first_path) {
            let c = curves(stage, &r.paths[0]);
            let qp: Vec<f64> = r.paths[0].iter().map(|x| x.tensors.stress_ratio).collect();
            let label = r.spec.label();
            lines.push(Series::data(
                format!("{label} DEM"),
                points(&c.deviatoric, &qp),
            ));
            lines.push(Series::fit(
                format!("{label} fit"),
                model_curve(&s.stress_ratio_fit, &c.deviatoric),
            ));
        }
        panels.push(Panel {
            title: format!("q/p along {}, each state", path_name(stage)),
            x: Axis::new("deviatoric strain from the prepared state", Dim::One),
            y: Axis::new("stress ratio q/p", Dim::One),
            series: lines,
            // The whole path: from the prepared state (strain 0, q/p near 0).
            include_x: vec![0.0],
            include_y: vec![0.0],
        });
    }
    plot::panels(path, &panels, &sweep.base.units)
}
