//! Mixed stress/strain control of the periodic cell (as YADE's Peri3dController): each
//! of the six independent components of the (upper-triangular) velocity gradient is
//! either prescribed or set by a servo that drives the matching stress component to a
//! target. The servo reads the same stress that the series reports.

use crate::scene::{Component, Direction, Path, Stage};
use nalgebra::{Matrix3, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// The six slots (row, column) of the velocity gradient, in the order of every table.
pub use grainlaw_cg::invariants::INDICES as SLOTS;

/// Resolved control of one slot: a rate in 1/time, or a stress target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Ctl {
    Rate(f64),
    Stress(f64),
}

/// Eulerian logarithmic (Hencky) strain of the cell, `½ ln(F Fᵀ)`, compression negative.
pub fn log_strain(f: &Matrix3<f64>) -> Matrix3<f64> {
    let e = SymmetricEigen::new(f * f.transpose());
    let mut out = Matrix3::zeros();
    for k in 0..3 {
        let v = e.eigenvectors.column(k);
        out += v * v.transpose() * (0.5 * e.eigenvalues[k].max(f64::MIN_POSITIVE).ln());
    }
    out
}

/// The controls of a stage and the slot whose integrated rate is its driving strain.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageControl {
    pub slots: [Ctl; 6],
    pub drive: Option<usize>,
}

/// Turns a stage into per-slot controls. `rate` is the stage's rate in 1/time, `stress`
/// the stress at the stage start (its lateral mean (σ_xx + σ_yy)/2 is the default
/// lateral stress of a triaxial stage: the lateral stress stays what it was).
pub fn stage_control(stage: &Stage, rate: f64, stress: &Matrix3<f64>, t_c: f64) -> StageControl {
    let s = match stage.direction {
        Direction::Loading => 1.0,
        Direction::Unloading => -1.0,
    };
    let zero = Ctl::Rate(0.0);
    let lateral = match stage.lateral_stress {
        Some(sl) => -sl,
        None => 0.5 * (stress[(0, 0)] + stress[(1, 1)]),
    };
    let (slots, drive) = match stage.path {
        Path::Isotropic => (
            [Ctl::Rate(-s * rate); 3]
                .into_iter()
                .chain([zero; 3])
                .collect(),
            Some(2),
        ),
        Path::Oedometric => (
            vec![zero, zero, Ctl::Rate(-s * rate), zero, zero, zero],
            Some(2),
        ),
        Path::Triaxial => (
            vec![
                Ctl::Stress(lateral),
                Ctl::Stress(lateral),
                Ctl::Rate(-s * rate),
                zero,
                zero,
                zero,
            ],
            Some(2),
        ),
        Path::SimpleShear => {
            let normal = match stage.lateral_stress {
                Some(sn) => Ctl::Stress(-sn),
                None => zero,
            };
            (
                vec![zero, normal, zero, zero, zero, Ctl::Rate(s * rate)],
                Some(5),
            )
        }
        Path::PureShear => (
            vec![
                Ctl::Rate(s * rate),
                Ctl::Rate(-s * rate),
                zero,
                zero,
                zero,
                zero,
            ],
            Some(0),
        ),
        Path::ConstantVolume => (
            vec![
                Ctl::Rate(0.5 * s * rate),
                Ctl::Rate(0.5 * s * rate),
                Ctl::Rate(-s * rate),
                zero,
                zero,
                zero,
            ],
            Some(2),
        ),
        Path::Custom => {
            let c = &stage.control;
            let given = [c.xx, c.yy, c.zz, c.yz, c.xz, c.xy];
            let slots: Vec<Ctl> = given
                .iter()
                .map(|g| match g {
                    Some(Component::Rate(r)) => Ctl::Rate(r / t_c),
                    Some(Component::Stress(x)) => Ctl::Stress(*x),
                    None => zero,
                })
                .collect();
            let drive = (0..6)
                .filter(|&k| matches!(slots[k], Ctl::Rate(r) if r != 0.0))
                .max_by(|&a, &b| {
                    let r = |k: usize| match slots[k] {
                        Ctl::Rate(r) => r.abs(),
                        Ctl::Stress(_) => 0.0,
                    };
                    r(a).total_cmp(&r(b))
                });
            (slots, drive)
        }
    };
    StageControl {
        slots: slots.try_into().expect("six slots"),
        drive,
    }
}

/// The servo of the stress-controlled slots: proportional–integral on the stress
/// error `e = σ_c − σ*_c`,
///
/// `L_c = −(1/M) [e/τ + ∫e dt/(6τ²)]`, clamped to `±rate_max`,
///
/// with `M` the modulus of the current contact network. With the right modulus the
/// error obeys `ë + ė/τ + e/(6τ²) = 0`: overdamped (no overshoot), and the integral
/// removes the lag a proportional servo keeps under a steady load (e.g. the lateral
/// stress of a triaxial test while the sample dilates). `M` follows the measured
/// contact network (the driver sets it every 20 steps from the current φ and
/// coordination, [`Servo::set_modulus`]); a modulus fitted to Δσ/Δε was tried and
/// drifted during plastic flow, where it traded off against the integral and left a
/// steady error of 2 %. The integral is frozen while the rate is clamped (no wind-up).
///
/// Nothing in it depends on the sign of the stress: a tensile target, or a stress that
/// crosses zero (a cohesive sample unloaded and pulled), is driven by the same error.
/// M is floored at the affine modulus of a network with C = 4, so a sample whose
/// contacts open on the way to failure keeps a finite, conservative gain.
///
/// Its whole state (the integral above all) is kept in a checkpoint: a servo started
/// afresh on resume would not continue the run bit for bit.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Servo {
    pub modulus: f64,
    pub tau: f64,
    pub rate_max: f64,
    dt: f64,
    integral: [f64; 6],
    /// Whether a stress-controlled slot ran at ±rate_max in the last step: the servo is
    /// still on its way to a target far away, not holding it.
    pub clamped: bool,
}

impl Servo {
    pub fn new(modulus: f64, tau: f64, rate_max: f64, dt: f64) -> Servo {
        Servo {
            modulus,
            tau,
            rate_max,
            dt,
            integral: [0.0; 6],
            clamped: false,
        }
    }

    pub fn set_modulus(&mut self, m: f64) {
        if m.is_finite() && m > 0.0 {
            self.modulus = m;
        }
    }

    /// The velocity gradient for the controls, given the symmetric stress.
    pub fn velocity_gradient(&mut self, slots: &[Ctl; 6], stress: &Matrix3<f64>) -> Matrix3<f64> {
        let mut l = Matrix3::zeros();
        let tau = self.tau;
        self.clamped = false;
        for (k, c) in slots.iter().enumerate() {
            l[SLOTS[k]] = match *c {
                Ctl::Rate(r) => r,
                Ctl::Stress(target) => {
                    let e = stress[SLOTS[k]] - target;
                    let raw = -(e / tau + self.integral[k] / (6.0 * tau * tau)) / self.modulus;
                    let clamped = raw.clamp(-self.rate_max, self.rate_max);
                    if clamped == raw {
                        self.integral[k] += e * self.dt;
                    } else {
                        self.clamped = true;
                    }
                    clamped
                }
            };
        }
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_strain_of_a_stretch_and_a_shear() {
        let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.9, 1.0, 1.2));
        let e = log_strain(&f);
        assert!((e[(0, 0)] - 0.9f64.ln()).abs() < 1e-14);
        assert!((e[(2, 2)] - 1.2f64.ln()).abs() < 1e-14);
        // Simple shear γ: ε_xy = asinh(γ/2)/... the trace of the Hencky strain is ln det F = 0.
        let g = Matrix3::new(1.0, 0.7, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(log_strain(&g).trace().abs() < 1e-14);
    }
}
