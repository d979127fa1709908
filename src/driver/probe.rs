//! Tangent stiffness by strain probes, in Mandel notation
//! (`ε = (ε_xx, ε_yy, ε_zz, √2 ε_yz, √2 ε_xz, √2 ε_xy)`, the same for σ), so that the
//! 6×6 matrix is a tensor: its eigenvalues, symmetry and norm mean what they say.
//!
//! From a relaxed state, each of the six directions is probed on its own copy of the
//! packing (Magnanimo et al. 2008; Kumar, Luding & Magnanimo 2014): a strain ramp of
//! size `δ` along the unit Mandel direction, relaxation at fixed cell, the reversed
//! ramp and relaxation again. With σ0 the start, σ1 after loading and σ2 after the
//! reversal, the columns are
//! - loading (incremental) tangent `(σ1 − σ0)/δ`, sliding and rearrangements included;
//! - elastic tangent `(σ1 − σ2)/δ`: the reversal is elastic (contacts that slid stick
//!   again), so the plastic part `σ2 − σ0` cancels.
//!
//! The cell's velocity gradient is upper triangular: a shear probe brings a spin
//! `W = skew(L) t` that turns the pre-stress by `W σ0 − σ0 W`, which is removed
//! (Jaumann), so the columns belong to the strain alone.

use super::experiment::Experiment;
use grainlaw_cg::invariants::sym;
use grainlaw_cg::invariants::INDICES as MANDEL;
use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector6};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How the probes are run.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ProbeSpec {
    /// Size δ of each increment (Mandel norm of the strain).
    pub strain: f64,
    /// Duration of each ramp, in contact durations t_c.
    pub ramp_time: f64,
    /// Relaxation ends when kinetic/elastic energy falls below this.
    pub kinetic_ratio: f64,
    /// Background damping rate during relaxation, in 1/t_c.
    pub damping: f64,
    /// Longest relaxation, in t_c.
    pub max_relax_time: f64,
}

impl Default for ProbeSpec {
    fn default() -> Self {
        ProbeSpec {
            strain: 1e-4,
            ramp_time: 100.0,
            kinetic_ratio: 1e-8,
            damping: 0.05,
            max_relax_time: 5000.0,
        }
    }
}

impl ProbeSpec {
    pub fn validate(&self, field: &str) -> Result<(), String> {
        use crate::scene::invalid;
        let check = |name: &str, v: f64, ok: bool, range: &str| {
            if ok {
                Ok(())
            } else {
                Err(invalid(&format!("{field}.{name}"), v, range))
            }
        };
        let s = self.strain;
        check(
            "strain",
            s,
            s.is_finite() && s > 0.0 && s <= 1e-2,
            "(0, 1e-2]",
        )?;
        let r = self.ramp_time;
        check("ramp_time", r, r.is_finite() && r >= 1.0, ">= 1 (t_c)")?;
        let k = self.kinetic_ratio;
        check(
            "kinetic_ratio",
            k,
            k.is_finite() && k > 0.0 && k < 1.0,
            "(0, 1)",
        )?;
        let d = self.damping;
        check("damping", d, (0.0..=1.0).contains(&d), "[0, 1] (1/t_c)")?;
        let m = self.max_relax_time;
        check("max_relax_time", m, m.is_finite() && m >= 1.0, ">= 1 (t_c)")
    }
}

/// A probed tangent and what it says.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Tangent {
    /// `(σ1 − σ2)/δ`, rows = stress, columns = strain direction (Mandel).
    pub elastic: [[f64; 6]; 6],
    /// `(σ1 − σ0)/δ`.
    pub loading: [[f64; 6]; 6],
    pub elastic_moduli: Moduli,
    pub loading_moduli: Moduli,
    /// Directions whose relaxations did not reach the kinetic-energy criterion.
    pub unrelaxed: Vec<usize>,
}

/// Invariant summary of a 6×6 Mandel tangent `D`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Moduli {
    /// `K = 1ᵀ D 1 / 9` over the normal block: Δp / Δ(−ε_v) for an isotropic increment.
    pub bulk: f64,
    /// `G = (tr D − 3K) / 10`: the isotropic part of the deviatoric block.
    pub shear: f64,
    /// Volumetric–deviatoric coupling: `|P_dev D m| / |D m|` for the unit volumetric
    /// direction m (0 for an isotropic tangent).
    pub coupling: f64,
    /// `|D − Dᵀ| / |D|` (Frobenius).
    pub asymmetry: f64,
    /// `|D − D_iso(K, G)| / |D|`.
    pub anisotropy: f64,
    /// Smallest eigenvalue of the symmetric part (positive: positive-definite).
    pub min_eigenvalue: f64,
}

impl Moduli {
    pub fn of(d: &Matrix6<f64>) -> Moduli {
        let ones = Vector6::new(1.0, 1.0, 1.0, 0.0, 0.0, 0.0);
        let bulk = (ones.transpose() * d * ones)[0] / 9.0;
        let shear = (d.trace() - 3.0 * bulk) / 10.0;
        let m = ones / 3f64.sqrt();
        let dm = d * m;
        let dev = dm - m * m.dot(&dm);
        let norm = d.norm().max(f64::MIN_POSITIVE);
        let symmetric = (d + d.transpose()) * 0.5;
        Moduli {
            bulk,
            shear,
            coupling: dev.norm() / dm.norm().max(f64::MIN_POSITIVE),
            asymmetry: (d - d.transpose()).norm() / norm,
            anisotropy: (d - isotropic(bulk, shear)).norm() / norm,
            min_eigenvalue: SymmetricEigen::new(symmetric).eigenvalues.min(),
        }
    }
}

/// `3K P_vol + 2G P_dev` in Mandel notation.
pub fn isotropic(bulk: f64, shear: f64) -> Matrix6<f64> {
    let mut d = Matrix6::zeros();
    for i in 0..3 {
        for j in 0..3 {
            d[(i, j)] = bulk - 2.0 / 3.0 * shear;
        }
        d[(i, i)] += 2.0 * shear;
        d[(i + 3, i + 3)] = 2.0 * shear;
    }
    d
}

/// Mandel components of a symmetric tensor.
pub fn mandel(s: &Matrix3<f64>) -> Vector6<f64> {
    let r2 = std::f64::consts::SQRT_2;
    Vector6::from_fn(|k, _| {
        let (i, j) = MANDEL[k];
        if k < 3 {
            s[(i, j)]
        } else {
            r2 * 0.5 * (s[(i, j)] + s[(j, i)])
        }
    })
}

/// The upper-triangular velocity gradient, per unit strain, whose symmetric part is the
/// unit Mandel direction `k` (a shear slot carries √2, half of it spin).
fn direction(k: usize) -> Matrix3<f64> {
    let mut l = Matrix3::zeros();
    l[MANDEL[k]] = if k < 3 { 1.0 } else { std::f64::consts::SQRT_2 };
    l
}

fn to_array(d: &Matrix6<f64>) -> [[f64; 6]; 6] {
    std::array::from_fn(|i| std::array::from_fn(|j| d[(i, j)]))
}

/// Probes the six directions of a relaxed state (in parallel, each on its own copy).
pub fn probe(base: &Experiment, spec: &ProbeSpec) -> Result<Tangent, String> {
    let t_c = base.t_c();
    let dt = base.sys.dt();
    let ramp_steps = ((spec.ramp_time * t_c / dt).round() as u64).max(1);
    let relax_steps = (spec.max_relax_time * t_c / dt) as u64;
    let damping = spec.damping / t_c;
    let sigma0 = base.stress();
    // Per direction: (elastic column, loading column, both relaxations converged).
    type Column = Result<(Vector6<f64>, Vector6<f64>, bool), String>;
    let columns: Vec<Column> = (0..6)
        .into_par_iter()
        .map(|k| {
            let mut exp = base.clone();
            let g = direction(k);
            let l = g * (spec.strain / (ramp_steps as f64 * dt));
            exp.strain(&l, ramp_steps)?;
            let ok1 = exp.relax(spec.kinetic_ratio, damping, relax_steps)?;
            let sigma1 = exp.stress();
            exp.strain(&(-l), ramp_steps)?;
            let ok2 = exp.relax(spec.kinetic_ratio, damping, relax_steps)?;
            let sigma2 = exp.stress();
            let w = (g - g.transpose()) * (0.5 * spec.strain);
            let spin = w * sigma0 - sigma0 * w;
            let loading = mandel(&sym(&(sigma1 - sigma0 - spin))) / spec.strain;
            let elastic = mandel(&sym(&(sigma1 - sigma2 - spin))) / spec.strain;
            Ok((elastic, loading, ok1 && ok2))
        })
        .collect();
    let mut elastic = Matrix6::zeros();
    let mut loading = Matrix6::zeros();
    let mut unrelaxed = Vec::new();
    for (k, c) in columns.into_iter().enumerate() {
        let (e, l, ok) = c?;
        elastic.set_column(k, &e);
        loading.set_column(k, &l);
        if !ok {
            unrelaxed.push(k);
        }
    }
    Ok(Tangent {
        elastic: to_array(&elastic),
        loading: to_array(&loading),
        elastic_moduli: Moduli::of(&elastic),
        loading_moduli: Moduli::of(&loading),
        unrelaxed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The isotropic tensor's invariants come back exactly, and a Mandel shear of
    /// γ/2 in ε_yz is γ/√2: the notation is the orthonormal one.
    #[test]
    fn isotropic_tensor_round_trips() {
        let d = isotropic(3.0, 2.0);
        let m = Moduli::of(&d);
        assert!((m.bulk - 3.0).abs() < 1e-14 && (m.shear - 2.0).abs() < 1e-14);
        assert!(m.coupling < 1e-14 && m.asymmetry == 0.0 && m.anisotropy < 1e-14);
        assert!(
            (m.min_eigenvalue - 4.0).abs() < 1e-13,
            "2G = 4 is the smallest"
        );
        let l = direction(3);
        let e = mandel(&sym(&l));
        assert!((e - Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0)).norm() < 1e-15);
    }
}
