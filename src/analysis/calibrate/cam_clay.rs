//! Modified Cam-Clay (Roscoe & Burland 1968; Wood 1990, ch. 4–7) in p–q:
//!
//! - yield and plastic potential f = q²/M² + p (p − p_c) (associated flow);
//! - hardening dp_c/p_c = (1 + e)/(λ − κ) dε_v^p;
//! - elasticity K = (1 + e) p/κ (integrated exactly along an elastic step, so that an
//!   isotropic unloading follows e = e_κ − κ ln p), G from a constant ν;
//! - normal compression line e = N − λ ln p, critical state line e = Γ − λ ln p with
//!   Γ = N − (λ − κ) ln 2 (p in the stress units of the scene);
//! - a state (e_0, p_0) lies on its κ-line, whose intersection with the NCL sets the
//!   initial p_c: ln p_c = (N − e_0 − κ ln p_0)/(λ − κ) (at least the yield through the
//!   current stress).
//!
//! Calibration route (Wood 1990): κ from the isotropic unloading branches, λ and N from
//! the isotropic loading of normally consolidated states (linear least squares in
//! e–ln p over the whole branches), M by Levenberg–Marquardt on the whole drained
//! triaxial paths, ν from the probes.

use super::{
    path_error, path_residuals, simulate, ElementPath, Material, Parameter, Quality, Test,
};
use crate::analysis::least_squares::{least_squares, linear};
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CamClay {
    pub lambda: f64,
    pub kappa: f64,
    pub m: f64,
    pub n: f64,
    pub nu: f64,
}

impl CamClay {
    pub fn gamma(&self) -> f64 {
        self.n - (self.lambda - self.kappa) * std::f64::consts::LN_2
    }

    /// The material point of a state (e_0, p_0, q_0).
    pub fn point(&self, e0: f64, p0: f64, q0: f64) -> Point {
        let on_ncl = ((self.n - e0 - self.kappa * p0.ln()) / (self.lambda - self.kappa)).exp();
        let through = p0 + q0 * q0 / (self.m * self.m * p0);
        Point {
            law: *self,
            p: p0,
            q: q0,
            pc: on_ncl.max(through),
            e: e0,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Point {
    pub law: CamClay,
    pub p: f64,
    pub q: f64,
    pub pc: f64,
    pub e: f64,
}

/// Sub-increments of a plastic step (forward Euler on the consistency condition with
/// the yield drift removed after each): 8 keep the step error on the NCL below 1e-4 of λ
/// at the calibration paths' row size.
const PLASTIC_SUBSTEPS: usize = 8;

impl Point {
    fn yield_value(&self, p: f64, q: f64, pc: f64) -> f64 {
        q * q / (self.law.m * self.law.m) + p * (p - pc)
    }

    fn shear_modulus(&self, k: f64) -> f64 {
        let nu = self.law.nu;
        3.0 * k * (1.0 - 2.0 * nu) / (2.0 * (1.0 + nu))
    }

    /// Elastic (p, q) after (dv, dq).
    fn elastic_trial(&self, dv: f64, dq: f64) -> (f64, f64) {
        let k = (1.0 + self.e) * self.p / self.law.kappa;
        let p = self.p * ((1.0 + self.e) * dv / self.law.kappa).exp();
        (p, self.q + 3.0 * self.shear_modulus(k) * dq)
    }

    fn elastic_step(&mut self, dv: f64, dq: f64) {
        let (p, q) = self.elastic_trial(dv, dq);
        self.p = p;
        self.q = q;
        self.e = (1.0 + self.e) * (-dv).exp() - 1.0;
    }

    fn plastic_step(&mut self, dv: f64, dq: f64) {
        let l = self.law;
        let k = (1.0 + self.e) * self.p / l.kappa;
        let g = self.shear_modulus(k);
        let fp = 2.0 * self.p - self.pc;
        let fq = 2.0 * self.q / (l.m * l.m);
        let theta = (1.0 + self.e) / (l.lambda - l.kappa);
        let denominator = k * fp * fp + 3.0 * g * fq * fq + self.p * self.pc * theta * fp;
        let multiplier = (k * fp * dv + 3.0 * g * fq * dq) / denominator;
        if multiplier <= 0.0 || denominator <= 0.0 {
            self.elastic_step(dv, dq);
            return;
        }
        self.p += k * (dv - multiplier * fp);
        self.q += 3.0 * g * (dq - multiplier * fq);
        self.pc *= (theta * multiplier * fp).exp();
        self.e = (1.0 + self.e) * (-dv).exp() - 1.0;
        // Back onto the yield surface through the new stress.
        self.pc = self.p + self.q * self.q / (l.m * l.m * self.p);
    }
}

impl Material for Point {
    fn p(&self) -> f64 {
        self.p
    }
    fn q(&self) -> f64 {
        self.q
    }
    fn elastic(&self) -> (f64, f64) {
        let k = (1.0 + self.e) * self.p / self.law.kappa;
        (k, self.shear_modulus(k))
    }
    fn update(&mut self, dv: f64, dq: f64) -> Result<(), String> {
        let (p, q) = self.elastic_trial(dv, dq);
        if self.yield_value(p, q, self.pc) <= 0.0 {
            self.elastic_step(dv, dq);
        } else {
            // The elastic part of the increment up to the yield surface, then plastic.
            let f0 = self.yield_value(self.p, self.q, self.pc);
            let alpha = if f0 < -1e-12 * self.pc * self.pc {
                let at = |a: f64| {
                    let (p, q) = self.elastic_trial(a * dv, a * dq);
                    self.yield_value(p, q, self.pc)
                };
                super::root(&at, 0.0, 1.0)
            } else {
                0.0
            };
            self.elastic_step(alpha * dv, alpha * dq);
            let n = PLASTIC_SUBSTEPS as f64;
            for _ in 0..PLASTIC_SUBSTEPS {
                self.plastic_step((1.0 - alpha) * dv / n, (1.0 - alpha) * dq / n);
            }
        }
        if !(self.p > 0.0 && self.pc.is_finite()) {
            return Err(format!(
                "Modified Cam-Clay: the state left the model's range (p = {:.4e}, p_c = {:.4e})",
                self.p, self.pc
            ));
        }
        Ok(())
    }
}

/// Slope of e against ln p over whole branches, one intercept per branch (faer least
/// squares); returns (slope, its standard error, the intercepts).
fn e_ln_p(branches: &[(Vec<f64>, Vec<f64>)]) -> Result<(f64, f64, Vec<f64>), String> {
    let nb = branches.len();
    let mut rows = Vec::new();
    let mut b = Vec::new();
    for (k, (p, e)) in branches.iter().enumerate() {
        for (&p, &e) in p.iter().zip(e) {
            let mut row = vec![0.0; nb + 1];
            row[0] = -p.ln();
            row[k + 1] = 1.0;
            rows.push(row);
            b.push(e);
        }
    }
    let ls = linear(&rows, &b)?;
    Ok((ls.params[0], ls.uncertainty[0], ls.params[1..].to_vec()))
}

/// What the calibration of Modified Cam-Clay found.
#[derive(Clone, Debug, Serialize)]
pub struct Calibrated {
    pub model: &'static str,
    pub states: &'static str,
    pub parameters: Vec<Parameter>,
    /// Γ of the law, and the DEM's own critical states for comparison.
    pub derived: Vec<Parameter>,
    /// None when the law does not apply (the reason in `note`).
    pub quality: Option<Quality>,
    pub note: Option<String>,
    /// Mean stress and volume fraction covered by the paths it was calibrated on.
    pub p_range: (f64, f64),
    pub phi_range: (f64, f64),
    #[serde(skip)]
    pub law: Option<CamClay>,
}

fn branch(path: &ElementPath, stage: usize) -> (Vec<f64>, Vec<f64>) {
    let r = path.stage_rows(stage);
    (path.p[r.clone()].to_vec(), path.e[r].to_vec())
}

/// Residuals on triaxial paths (q/p and ε_v, `path_residuals`).
fn residuals(law: CamClay, paths: &[&ElementPath]) -> Vec<f64> {
    path_residuals(paths, |path| Ok(law.point(path.e[0], path.p[0], path.q[0])))
}

/// Calibrates on `isotropic` loading–unloading paths (those in `normally_consolidated`
/// give λ and N; all give κ), the `triaxial` paths (M), with Poisson's ratio `nu` (from
/// the probes); runs it on `predicted` without refitting.
pub fn calibrate(
    states: &'static str,
    isotropic: &[&ElementPath],
    normally_consolidated: &[&ElementPath],
    triaxial: &[&ElementPath],
    predicted: &[&ElementPath],
    nu: f64,
) -> Result<Calibrated, String> {
    let unloading: Vec<_> = isotropic
        .iter()
        .filter(|p| p.stage_starts.len() > 1)
        .map(|p| branch(p, 1))
        .collect();
    if unloading.is_empty() || normally_consolidated.is_empty() || triaxial.is_empty() {
        return Err(format!(
            "Modified Cam-Clay ({states}): needs isotropic loading–unloading paths, a normally \
             consolidated state and drained triaxial paths (got {} unloading branches, {} NC \
             states, {} triaxial paths)",
            unloading.len(),
            normally_consolidated.len(),
            triaxial.len()
        ));
    }
    let (kappa, kappa_err, _) = e_ln_p(&unloading)?;
    let loading: Vec<_> = normally_consolidated.iter().map(|p| branch(p, 0)).collect();
    let (lambda, lambda_err, intercepts) = e_ln_p(&loading)?;
    let n = intercepts.iter().sum::<f64>() / intercepts.len() as f64;
    let par = |symbol, value, unc: Option<f64>, unit, meaning| Parameter {
        symbol,
        value,
        uncertainty: unc,
        unit,
        meaning,
    };
    let mut parameters = vec![
        par(
            "lambda",
            lambda,
            Some(lambda_err),
            "1",
            "slope of the NCL in e–ln p (isotropic loading)",
        ),
        par(
            "kappa",
            kappa,
            Some(kappa_err),
            "1",
            "slope of the unloading lines in e–ln p",
        ),
        par("N", n, None, "1", "e on the NCL at p = 1 stress unit"),
        par("nu", nu, None, "1", "Poisson's ratio (probes)"),
    ];
    let range = |f: &dyn Fn(&ElementPath) -> Vec<f64>| {
        triaxial
            .iter()
            .chain(isotropic)
            .flat_map(|p| f(p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            })
    };
    let p_range = range(&|p| p.p.clone());
    let phi_range = range(&|p| p.e.iter().map(|e| 1.0 / (1.0 + e)).collect());
    if lambda <= 1.05 * kappa {
        return Ok(Calibrated {
            model: "modified_cam_clay",
            states,
            parameters,
            derived: vec![],
            quality: None,
            note: Some(format!(
                "not applicable: λ = {lambda:.4} is not above κ = {kappa:.4} (the isotropic \
                 compression of these states is reversible: no plastic volumetric strain, so \
                 Cam-Clay's hardening modulus (λ − κ) is not positive)"
            )),
            p_range,
            phi_range,
            law: None,
        });
    }
    let m0 = {
        let etas: Vec<f64> = triaxial
            .iter()
            .map(|p| {
                let n = p.len();
                (4 * n / 5..n).map(|i| p.q[i] / p.p[i]).sum::<f64>() / (n - 4 * n / 5) as f64
            })
            .collect();
        etas.iter().sum::<f64>() / etas.len() as f64
    };
    let with_m = |m: f64| CamClay {
        lambda,
        kappa,
        m,
        n,
        nu,
    };
    let ls = least_squares(
        &format!("Modified Cam-Clay ({states}), M"),
        &|v| residuals(with_m(v[0]), triaxial),
        vec![m0],
    )?;
    let law = with_m(ls.params[0]);
    // A path the law follows at M but not at M ± 1e-6 M (an overconsolidated state's
    // dry-side yield, where the explicit plastic step turns elastic when its multiplier
    // changes sign and the triaxial control's secant finds no σ_r) makes the Jacobian
    // infinite: the covariance is then not a standard error (it came out as 0), and M's
    // is null, said in `note`.
    let m_err = Some(ls.uncertainty[0]).filter(|u| u.is_finite() && *u > 0.0);
    let note = m_err.is_none().then(|| {
        let follows =
            |p: &ElementPath, m: f64| simulate(with_m(m).point(p.e[0], p.p[0], p.q[0]), p).is_ok();
        let lost: Vec<&str> = triaxial
            .iter()
            .filter(|p| !follows(p, law.m * (1.0 - 1e-6)) || !follows(p, law.m * (1.0 + 1e-6)))
            .map(|p| p.label.as_str())
            .collect();
        if lost.is_empty() {
            "M's standard error is null: the LM covariance is singular".to_string()
        } else {
            format!(
                "M's standard error is null: the law follows {} at M but not at \
                 M ± 1e-6 M, so the LM covariance is not finite",
                lost.join(", ")
            )
        }
    });
    parameters.insert(2, par("M", law.m, m_err, "1", "critical stress ratio q/p"));
    let run = |paths: &[&ElementPath]| -> Result<Vec<_>, String> {
        paths
            .iter()
            .map(|p| {
                Ok(path_error(
                    p,
                    &simulate(law.point(p.e[0], p.p[0], p.q[0]), p)?,
                ))
            })
            .collect()
    };
    let fitted = run(triaxial)?;
    let predicted = run(predicted)?;
    let _ = Test::Triaxial;
    Ok(Calibrated {
        model: "modified_cam_clay",
        states,
        parameters,
        derived: vec![par(
            "Gamma",
            law.gamma(),
            None,
            "1",
            "e on the CSL at p = 1: N − (λ − κ) ln 2",
        )],
        quality: Some(Quality {
            rms_residual: ls.rms_residual,
            iterations: ls.iterations,
            fitted,
            predicted,
        }),
        note,
        p_range,
        phi_range,
        law: Some(law),
    })
}
