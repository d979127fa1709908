//! What a sweep's results mean, as typed parameters before anything is written: per
//! path the peak, residual and dilatancy with saturation fits; over the states the
//! isotropic relations p(φ), C*(φ), the moduli K(p), G(p) and the critical state.

use super::runner::StateResult;
use super::sweep::{path_name, SweepScene};
use crate::analysis::fit::{fit, Fit, Model};
use crate::driver::control::{stage_control, SLOTS};
use crate::driver::experiment::Row;
use crate::scene::{Direction, Path as LoadPath, Stage};
use grainlaw_cg::invariants::{deviator, sym};
use serde::Serialize;

/// Summary of one path from one state.
#[derive(Clone, Debug, Serialize)]
pub struct PathSummary {
    pub path: String,
    pub state: String,
    pub peak_stress_ratio: f64,
    pub deviatoric_strain_at_peak: f64,
    /// Mean over the last fifth of the driving strain.
    pub residual_stress_ratio: f64,
    pub residual_phi: f64,
    pub residual_p: f64,
    /// Triaxial compression: `asin(3M/(6+M))` of the peak and residual M = q/p.
    pub peak_friction_angle_deg: Option<f64>,
    pub residual_friction_angle_deg: Option<f64>,
    /// Triaxial compression: largest `asin(−dε_v/(2 dε_1 − dε_v))` over windows of
    /// a tenth of the path (compression positive; positive: dilation).
    pub dilatancy_angle_deg: Option<f64>,
    /// Exponential saturation of q/p and of the signed fabric anisotropy with the
    /// deviatoric strain.
    pub stress_ratio_fit: Option<Fit>,
    pub anisotropy_fit: Option<Fit>,
}

/// Per-row curves of a path, strains from the prepared state.
pub struct Curves {
    pub drive: Vec<f64>,
    pub deviatoric: Vec<f64>,
    pub volumetric: Vec<f64>,
}

pub fn curves(stage: &Stage, rows: &[Row]) -> Curves {
    let start = rows[0].strain;
    // Only the driving slot is used, which does not depend on the rate's scale.
    let control = stage_control(stage, stage.rate, &rows[0].tensors.stress, 1.0);
    let mut c = Curves {
        drive: vec![],
        deviatoric: vec![],
        volumetric: vec![],
    };
    // The drive is the length of the path in its driving strain, so that it keeps
    // growing along an unloading stage after a loading one (`[[sweep.path.then]]`).
    let mut last = 0.0;
    for r in rows {
        let e = sym(&(r.strain - start));
        let d = deviator(&e);
        c.deviatoric
            .push((2.0 / 3.0 * d.component_mul(&d).sum()).sqrt());
        c.volumetric.push(-e.trace());
        let x = match control.drive {
            Some(k) => e[SLOTS[k]],
            None => *c.deviatoric.last().unwrap(),
        };
        let length = c.drive.last().copied().unwrap_or(0.0) + (x - last).abs();
        last = x;
        c.drive.push(length);
    }
    c
}

pub fn friction_angle(m: f64) -> f64 {
    (3.0 * m / (6.0 + m)).clamp(-1.0, 1.0).asin().to_degrees()
}

fn summarise(stage: &Stage, state: &str, rows: &[Row]) -> PathSummary {
    let c = curves(stage, rows);
    let qp: Vec<f64> = rows.iter().map(|r| r.tensors.stress_ratio).collect();
    let end = *c.drive.last().unwrap_or(&0.0);
    let tail: Vec<usize> = (0..rows.len())
        .filter(|&i| c.drive[i] >= 0.8 * end)
        .collect();
    let mean =
        |f: &dyn Fn(usize) -> f64| tail.iter().map(|&i| f(i)).sum::<f64>() / tail.len() as f64;
    let peak = (0..qp.len())
        .max_by(|&a, &b| qp[a].total_cmp(&qp[b]))
        .unwrap_or(0);
    let residual = mean(&|i| qp[i]);
    let compression = stage.path == LoadPath::Triaxial && stage.direction == Direction::Loading;
    let dilatancy = compression.then(|| {
        // ε_1 = driving (axial) compression, ε_v compression positive.
        let w = (rows.len() / 10).max(3);
        (0..rows.len().saturating_sub(w))
            .map(|i| {
                let d1 = c.drive[i + w] - c.drive[i];
                let dv = c.volumetric[i + w] - c.volumetric[i];
                (-dv / (2.0 * d1 - dv)).clamp(-1.0, 1.0).asin().to_degrees()
            })
            .fold(f64::NEG_INFINITY, f64::max)
    });
    let saturation = |ys: Vec<f64>| {
        let xs = c.deviatoric[1..].to_vec();
        (xs.len() >= 4)
            .then(|| fit(Model::Saturation, &xs, &ys[1..], None).ok())
            .flatten()
    };
    PathSummary {
        path: path_name(stage),
        state: state.to_string(),
        peak_stress_ratio: qp[peak],
        deviatoric_strain_at_peak: c.deviatoric[peak],
        residual_stress_ratio: residual,
        residual_phi: mean(&|i| rows[i].tensors.volume_fraction),
        residual_p: mean(&|i| rows[i].tensors.p),
        peak_friction_angle_deg: compression.then(|| friction_angle(qp[peak])),
        residual_friction_angle_deg: compression.then(|| friction_angle(residual)),
        dilatancy_angle_deg: dilatancy,
        stress_ratio_fit: saturation(qp.clone()),
        anisotropy_fit: saturation(rows.iter().map(|r| r.tensors.anisotropy).collect()),
    }
}

/// The sweep's fitted relations and path summaries (`params.json`, less the header).
#[derive(Serialize)]
pub struct Analysis {
    /// Isotropic relations over the prepared states: p(φ), C*(φ).
    pub pressure_fit: Option<Fit>,
    pub coordination_fit: Option<Fit>,
    /// Power laws of the probed elastic moduli with p: K = a p^n, G = a p^n.
    pub bulk_modulus_fit: Option<Fit>,
    pub shear_modulus_fit: Option<Fit>,
    /// Critical state from the residual of the triaxial compressions: M = q/p (mean
    /// and its standard error), its friction angle, and φ_cs = a + b ln p.
    pub critical_stress_ratio: Option<(f64, f64)>,
    pub critical_friction_angle_deg: Option<f64>,
    pub critical_state_line: Option<Fit>,
    /// Every path of every state, state by state.
    pub paths: Vec<PathSummary>,
    /// Elasto-plastic laws calibrated on the element tests.
    pub calibration: super::calibration::Calibration,
    pub warnings: Vec<String>,
    #[serde(skip)]
    paths_per_state: usize,
}

impl Analysis {
    /// The path summaries of each state, in the order of the results.
    pub fn by_state(&self) -> Vec<&[PathSummary]> {
        if self.paths_per_state == 0 {
            return Vec::new();
        }
        self.paths.chunks(self.paths_per_state).collect()
    }
}

/// Per state: (φ, p, C*) of the prepared state.
pub fn isotropic(results: &[StateResult]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let t = |f: fn(&StateResult) -> f64| results.iter().map(f).collect::<Vec<_>>();
    (
        t(|r| r.prepared.tensors.volume_fraction),
        t(|r| r.prepared.tensors.p),
        t(|r| r.prepared.tensors.coordination_corrected),
    )
}

/// Per state: the probed elastic (K, G), when every state was probed.
pub fn moduli(results: &[StateResult]) -> Option<(Vec<f64>, Vec<f64>)> {
    let tangents: Option<Vec<_>> = results.iter().map(|r| r.tangent.as_ref()).collect();
    tangents.map(|t| {
        (
            t.iter().map(|t| t.elastic_moduli.bulk).collect(),
            t.iter().map(|t| t.elastic_moduli.shear).collect(),
        )
    })
}

fn maybe_fit(model: Model, xs: &[f64], ys: &[f64]) -> Option<Fit> {
    (xs.len() > model.names().len())
        .then(|| fit(model, xs, ys, None).ok())
        .flatten()
}

/// Everything the sweep's results say, fitted.
pub fn analyse(sweep: &SweepScene, results: &[StateResult]) -> Analysis {
    let mut summaries: Vec<Vec<PathSummary>> = Vec::new();
    let mut warnings = Vec::new();
    for r in results {
        let label = r.spec.label();
        let per = sweep
            .sweep
            .paths
            .iter()
            .zip(&r.paths)
            .map(|(stage, rows)| summarise(stage, &label, rows))
            .collect();
        summaries.push(per);
        warnings.extend(r.warnings.iter().map(|w| format!("state {label}: {w}")));
    }
    let (phi, p, cstar) = isotropic(results);
    let pressure_fit = maybe_fit(Model::JammingPressure, &phi, &p);
    let coordination_fit = maybe_fit(Model::Coordination, &phi, &cstar);
    let (bulk_modulus_fit, shear_modulus_fit) = match moduli(results) {
        Some((k, g)) => (
            maybe_fit(Model::PowerLaw, &p, &k),
            maybe_fit(Model::PowerLaw, &p, &g),
        ),
        None => (None, None),
    };
    let triax: Vec<&PathSummary> = summaries
        .iter()
        .flatten()
        .filter(|s| s.residual_friction_angle_deg.is_some())
        .collect();
    let critical_stress_ratio = (!triax.is_empty()).then(|| {
        let n = triax.len() as f64;
        let m = triax.iter().map(|s| s.residual_stress_ratio).sum::<f64>() / n;
        let var = triax
            .iter()
            .map(|s| (s.residual_stress_ratio - m).powi(2))
            .sum::<f64>()
            / (n - 1.0).max(1.0);
        (m, (var / n).sqrt())
    });
    let critical_state_line = maybe_fit(
        Model::Linear,
        &triax.iter().map(|s| s.residual_p.ln()).collect::<Vec<_>>(),
        &triax.iter().map(|s| s.residual_phi).collect::<Vec<_>>(),
    );
    Analysis {
        critical_friction_angle_deg: critical_stress_ratio.map(|(m, _)| friction_angle(m)),
        pressure_fit,
        coordination_fit,
        bulk_modulus_fit,
        shear_modulus_fit,
        critical_stress_ratio,
        critical_state_line,
        paths: summaries.iter().flatten().cloned().collect(),
        calibration: super::calibration::calibrate(sweep, results),
        warnings,
        paths_per_state: sweep.sweep.paths.len(),
    }
}
