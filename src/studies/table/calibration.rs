//! The elasto-plastic laws calibrated on a sweep's element tests (`params.json`
//! `calibration`), and their predictions beside the DEM along every path
//! (`calibration/NAME_STATE.csv`).

use super::runner::StateResult;
use super::sweep::{path_name, StateSpec, SweepScene};
use crate::analysis::calibrate::{
    cam_clay, drucker_prager, opensees_dp, sanisand, simulate, young_poisson, ElementPath,
    Prediction, Test,
};
use crate::driver::experiment::Row;
use crate::outputs::Table;
use crate::scene::{Direction, Path as LoadPath, Stage};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize, Default)]
pub struct Calibration {
    /// One set per class of states (dense: frictionless preparation; loose:
    /// `sweep.loose`), fitted to its drained triaxial paths.
    pub drucker_prager: Vec<drucker_prager::Calibrated>,
    /// One set per state, fitted to the state's own triaxial path and its furthest
    /// oedometric path together (the laboratory's pair of tests) with its class's
    /// attraction: the plastic parameters as functions of the state (p, φ), as the
    /// elasticity already is (the probed K and G), where one set per class cannot
    /// follow the peak and the dilatancy over a decade of p (Bolton 1986: both fall
    /// with ln p at a given density). The sets per class predict the oedometers.
    pub drucker_prager_states: Vec<drucker_prager::Calibrated>,
    /// OpenSees' `nDMaterial DruckerPrager` fitted in its own parameters to each
    /// state's triaxial path (it hardens in cohesion and dilates at a constant rate, so
    /// grainlaw's law does not translate into it): what `opensees/` writes per state.
    pub opensees_drucker_prager: Vec<opensees_dp::Calibrated>,
    pub modified_cam_clay: Option<cam_clay::Calibrated>,
    /// One set for the loose and dense states together, fitted to every triaxial path,
    /// predicting the oedometric paths.
    pub sanisand: Option<sanisand::Calibrated>,
    /// Why a law could not be calibrated on this sweep.
    pub errors: Vec<String>,
    /// Every calibration path, with each law's prediction.
    #[serde(skip)]
    pub curves: Vec<(ElementPath, Vec<(&'static str, Prediction)>)>,
}

/// A DEM path in the axisymmetric invariants (compression positive).
fn element_path(
    label: String,
    state: String,
    test: Test,
    loose: bool,
    r: &StateResult,
    rows: &[Row],
) -> ElementPath {
    let start = rows[0].strain;
    let mut path = ElementPath {
        label,
        state,
        test,
        loose,
        eps_a: vec![],
        eps_v: vec![],
        eps_q: vec![],
        p: vec![],
        q: vec![],
        e: vec![],
        stage_starts: vec![0],
        elastic: r
            .tangent
            .as_ref()
            .map(|t| (t.elastic_moduli.bulk, t.elastic_moduli.shear)),
    };
    for (i, row) in rows.iter().enumerate() {
        let e = row.strain - start;
        let (ea, er) = (-e[(2, 2)], -0.5 * (e[(0, 0)] + e[(1, 1)]));
        let s = &row.tensors.stress;
        let (sa, sr) = (-s[(2, 2)], -0.5 * (s[(0, 0)] + s[(1, 1)]));
        path.eps_a.push(ea);
        path.eps_v.push(ea + 2.0 * er);
        path.eps_q.push(2.0 * (ea - er) / 3.0);
        path.p.push((sa + 2.0 * sr) / 3.0);
        path.q.push(sa - sr);
        path.e.push(1.0 / row.tensors.volume_fraction - 1.0);
        if i > 1 && row.stage != rows[i - 1].stage {
            path.stage_starts.push(i);
        }
    }
    path
}

fn test_of(stage: &Stage) -> Option<Test> {
    match (stage.path, stage.direction) {
        (LoadPath::Triaxial, Direction::Loading) => Some(Test::Triaxial),
        (LoadPath::Oedometric | LoadPath::Isotropic, _) => Some(Test::Strain),
        _ => None,
    }
}

pub fn calibrate(sweep: &SweepScene, results: &[StateResult]) -> Calibration {
    let mut paths: Vec<(ElementPath, LoadPath, Option<f64>)> = Vec::new();
    for r in results {
        let loose = matches!(r.spec, StateSpec::LoosePressure(_));
        for (stage, rows) in sweep.sweep.paths.iter().zip(&r.paths) {
            if let (Some(test), true) = (test_of(stage), rows.len() > 2) {
                let label = format!("{}_{}", path_name(stage), r.spec.label());
                paths.push((
                    element_path(label, r.spec.label(), test, loose, r, rows),
                    stage.path,
                    r.spec.pressure(),
                ));
            }
        }
    }
    let of = |loose: bool, kind: LoadPath| -> Vec<&ElementPath> {
        paths
            .iter()
            .filter(|(p, k, _)| p.loose == loose && *k == kind)
            .map(|(p, _, _)| p)
            .collect()
    };
    // The three laws (and Drucker–Prager's classes and states) are fitted
    // independently, each by LM over whole paths (seconds to tens of seconds): on the
    // pool side by side, their results kept in this order. Drucker–Prager per class on
    // the class's triaxial paths, per state on the state's own triaxial and oedometric
    // paths with the class's critical envelope (its attraction, and its η_cs as a start).
    let drucker_prager = || -> Vec<Result<drucker_prager::Calibrated, String>> {
        [(false, "dense"), (true, "loose")]
            .par_iter()
            .filter_map(|&(loose, name)| {
                let triaxial = of(loose, LoadPath::Triaxial);
                (!triaxial.is_empty()).then(|| {
                    drucker_prager::calibrate(
                        name,
                        &triaxial,
                        &of(loose, LoadPath::Oedometric),
                        None,
                    )
                })
            })
            .collect()
    };
    // Per state: grainlaw's set, then OpenSees' DruckerPrager fitted from it to the
    // state's triaxial path (on the pool beside the other laws' fits).
    type StateSets = (
        drucker_prager::Calibrated,
        Result<opensees_dp::Calibrated, String>,
    );
    let drucker_prager_states = || -> Vec<Result<StateSets, String>> {
        let triaxial: Vec<&ElementPath> = paths
            .iter()
            .filter(|(_, k, _)| *k == LoadPath::Triaxial)
            .map(|(p, _, _)| p)
            .collect();
        // The class's envelope once per class (dense, loose), not once per state.
        let envelopes =
            [false, true].map(|loose| drucker_prager::envelope(&of(loose, LoadPath::Triaxial)));
        triaxial
            .par_iter()
            .map(|path| {
                let mut oedometric: Vec<&ElementPath> = of(path.loose, LoadPath::Oedometric)
                    .into_iter()
                    .filter(|p| p.state == path.state)
                    .collect();
                // The state's furthest oedometric path joins the fit; the shorter ones
                // start as it does (same state, same control) and are run as predicted.
                let furthest = (0..oedometric.len()).max_by(|&i, &j| {
                    let end = |k: usize| oedometric[k].eps_a.last().copied().unwrap_or(0.0);
                    end(i).total_cmp(&end(j))
                });
                let mut fitted = vec![*path];
                fitted.extend(furthest.map(|k| oedometric.remove(k)));
                let class = envelopes[usize::from(path.loose)].clone()?;
                let set =
                    drucker_prager::calibrate(&path.state, &fitted, &oedometric, Some(class))?;
                let shear = path.elastic.map_or(0.0, |(_, g)| g);
                let opensees = opensees_dp::calibrate(
                    &set.states,
                    path,
                    &set.law,
                    set.law.a,
                    opensees_dp::REGULARISATION * shear,
                );
                Ok((set, opensees))
            })
            .collect()
    };
    // Cam-Clay describes the loose side of the critical state; calibrated on the loose
    // states when the sweep has them, predicting the others.
    let cam_clay = || -> Option<Result<cam_clay::Calibrated, String>> {
        let loose = paths.iter().any(|(p, _, _)| p.loose);
        let isotropic = of(loose, LoadPath::Isotropic);
        let top = paths
            .iter()
            .filter(|(p, _, _)| p.loose == loose)
            .filter_map(|(_, _, pressure)| *pressure)
            .fold(f64::NEG_INFINITY, f64::max);
        let nc: Vec<&ElementPath> = paths
            .iter()
            .filter(|(p, k, pr)| p.loose == loose && *k == LoadPath::Isotropic && *pr == Some(top))
            .map(|(p, _, _)| p)
            .collect();
        let triaxial = of(loose, LoadPath::Triaxial);
        let mut predicted = of(!loose, LoadPath::Triaxial);
        predicted.extend(of(loose, LoadPath::Oedometric));
        let nus: Vec<f64> = triaxial
            .iter()
            .filter_map(|p| p.elastic.map(|(k, g)| young_poisson(k, g).1))
            .collect();
        if isotropic.is_empty() || triaxial.is_empty() || nus.is_empty() {
            return None;
        }
        let nu = nus.iter().sum::<f64>() / nus.len() as f64;
        let class = if loose { "loose" } else { "dense" };
        Some(cam_clay::calibrate(
            class, &isotropic, &nc, &triaxial, &predicted, nu,
        ))
    };
    // SANISAND describes loose and dense states with one set: all triaxial paths.
    let sanisand = || -> Option<Result<sanisand::Calibrated, String>> {
        let all = |kind: LoadPath| -> Vec<&ElementPath> {
            paths
                .iter()
                .filter(|(_, k, _)| *k == kind)
                .map(|(p, _, _)| p)
                .collect()
        };
        let triaxial = all(LoadPath::Triaxial);
        (!triaxial.is_empty()).then(|| sanisand::calibrate(&triaxial, &all(LoadPath::Oedometric)))
    };
    let ((dp, dp_states), (mcc, san)) = rayon::join(
        || rayon::join(drucker_prager, drucker_prager_states),
        || rayon::join(cam_clay, sanisand),
    );
    let mut out = Calibration::default();
    for c in dp {
        match c {
            Ok(c) => out.drucker_prager.push(c),
            Err(e) => out.errors.push(e),
        }
    }
    for c in dp_states {
        match c {
            Ok((c, opensees)) => {
                out.drucker_prager_states.push(c);
                match opensees {
                    Ok(o) => out.opensees_drucker_prager.push(o),
                    Err(e) => out.errors.push(e),
                }
            }
            Err(e) => out.errors.push(e),
        }
    }
    match mcc {
        Some(Ok(c)) => out.modified_cam_clay = Some(c),
        Some(Err(e)) => out.errors.push(e),
        None => {}
    }
    match san {
        Some(Ok(c)) => out.sanisand = Some(c),
        Some(Err(e)) => out.errors.push(e),
        None => {}
    }
    for (path, _, _) in paths {
        let mut preds = Vec::new();
        if let Some(dp) = out
            .drucker_prager
            .iter()
            .find(|c| (c.states == "loose") == path.loose)
        {
            if let Ok(pr) = drucker_prager::start(dp.law, &path).and_then(|m| simulate(m, &path)) {
                preds.push(("drucker_prager", pr));
            }
        }
        if let Some(dp) = out
            .drucker_prager_states
            .iter()
            .find(|c| c.states == path.state)
        {
            if let Ok(pr) = drucker_prager::start(dp.law, &path).and_then(|m| simulate(m, &path)) {
                preds.push(("drucker_prager_state", pr));
            }
        }
        if let Some(set) = out
            .opensees_drucker_prager
            .iter()
            .find(|c| c.states == path.state)
        {
            if let Ok(pr) = drucker_prager::start(set.law, &path).and_then(|m| simulate(m, &path)) {
                preds.push(("opensees_drucker_prager", pr));
            }
        }
        if let Some(law) = out.modified_cam_clay.as_ref().and_then(|c| c.law) {
            if let Ok(pr) = simulate(law.point(path.e[0], path.p[0], path.q[0]), &path) {
                preds.push(("modified_cam_clay", pr));
            }
        }
        if let Some(law) = out.sanisand.as_ref().map(|c| c.law) {
            if let Ok(pr) = simulate(law.point(path.e[0], path.p[0], path.q[0]), &path) {
                preds.push(("sanisand", pr));
            }
        }
        out.curves.push((path, preds));
    }
    out
}

/// `calibration/NAME_STATE.csv`: the DEM path in the axisymmetric invariants
/// (compression positive, stress units of the scene) and each law's prediction.
pub fn write_curves(c: &Calibration, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for (path, preds) in &c.curves {
        let mut t = Table::default();
        t.push_f64("eps_a", path.eps_a.clone());
        t.push_f64("eps_v", path.eps_v.clone());
        t.push_f64("eps_q", path.eps_q.clone());
        t.push_f64("p", path.p.clone());
        t.push_f64("q", path.q.clone());
        t.push_f64("stress_ratio", ratio(&path.q, &path.p));
        t.push_f64("void_ratio", path.e.clone());
        for (name, pr) in preds {
            t.push_f64(&format!("{name}_p"), pr.p.clone());
            t.push_f64(&format!("{name}_q"), pr.q.clone());
            t.push_f64(&format!("{name}_stress_ratio"), ratio(&pr.q, &pr.p));
            t.push_f64(&format!("{name}_eps_v"), pr.eps_v.clone());
        }
        t.write_csv(&dir.join(format!("{}.csv", path.label)))?;
    }
    Ok(())
}

fn ratio(q: &[f64], p: &[f64]) -> Vec<f64> {
    q.iter().zip(p).map(|(q, p)| q / p).collect()
}
