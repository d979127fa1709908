//! `report.png`: the states and their fits.

use super::analysis::{curves, isotropic, moduli, Analysis};
use super::runner::StateResult;
use super::sweep::SweepScene;
use crate::analysis::fit::Fit;
use crate::outputs::plot;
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
    let mut panels = vec![
        plot::Panel {
            title: "p(φ): states and jamming fit",
            x_label: "φ",
            y_label: "p",
            curves: vec![
                ("DEM", points(phi, p)),
                ("fit", model_curve(&params.pressure_fit, phi)),
            ],
        },
        plot::Panel {
            title: "C*(φ)",
            x_label: "φ",
            y_label: "C*",
            curves: vec![
                ("DEM", points(phi, &cstar)),
                ("fit", model_curve(&params.coordination_fit, phi)),
            ],
        },
    ];
    if let Some((k, g)) = moduli(results) {
        panels.push(plot::Panel {
            title: "probed moduli",
            x_label: "p",
            y_label: "K, G",
            curves: vec![
                ("K", points(p, &k)),
                ("K fit", model_curve(&params.bulk_modulus_fit, p)),
                ("G", points(p, &g)),
                ("G fit", model_curve(&params.shear_modulus_fit, p)),
            ],
        });
    }
    let labels: Vec<(String, String)> = results
        .iter()
        .map(|r| (r.spec.label(), format!("{} fit", r.spec.label())))
        .collect();
    if let Some(stage) = sweep.sweep.paths.first() {
        let mut lines = Vec::new();
        let first_path = params.paths.iter().step_by(sweep.sweep.paths.len());
        for ((r, s), (dem, fit)) in results.iter().zip(first_path).zip(&labels) {
            let c = curves(stage, &r.paths[0]);
            let qp: Vec<f64> = r.paths[0].iter().map(|x| x.tensors.stress_ratio).collect();
            lines.push((dem.as_str(), points(&c.deviatoric, &qp)));
            lines.push((
                fit.as_str(),
                model_curve(&s.stress_ratio_fit, &c.deviatoric),
            ));
        }
        panels.push(plot::Panel {
            title: "q/p along the first path, each state",
            x_label: "deviatoric strain",
            y_label: "q/p",
            curves: lines,
        });
    }
    plot::panels(path, &panels)
}
