//! Torsion resistance (Luding 2008; the seed lecture; MercuryDPM's
//! `TorsionFrictionSpecies`): a spring-dashpot on the torsion velocity
//! `v_o = a12 n · (ω_i − ω_j)` with a Coulomb limit `μ_o` on the adhesion-augmented
//! normal load. Its "force" f_o acts through the torque `T_i = a12 f_o n`
//! (`T_j = −T_i`), power `f_o v_o`. Only ω_i − ω_j along n enters: a rigid rotation of
//! the pair makes no torque.
//!
//! Scene table `[contact.torsion] model = "coulomb"` ([`ResistanceSpec`]); a stage may
//! change `friction`.

use super::super::error::ContactError;
use super::super::spec::{LawSpec, PartContext};
use super::super::{ContactState, Dissipation, NormalForce, Part};
use super::{resistance_law, Resistance, ResistanceSpec, TorqueLaw};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorsionSpring(pub Resistance);

/// `[contact.torsion] model = "coulomb"`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(transparent)]
pub struct TorsionSpringSpec(pub ResistanceSpec);

resistance_law!(TorsionSpring, TorsionSpringSpec, "stage.contact.torsion");

/// The torsion spring ξ_o (a twist length along n) and whether it slips.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistHistory {
    pub spring: f64,
    pub sliding: bool,
}

impl Part for TorsionSpring {
    type History = TwistHistory;

    fn energy(&self, _s: &ContactState, h: &TwistHistory) -> f64 {
        0.5 * self.0.k * h.spring * h.spring
    }

    fn coefficients(&self) -> &'static [(&'static str, &'static str)] {
        Resistance::COEFFICIENTS
    }

    fn set(&mut self, name: &str, value: f64) -> Result<(), ContactError> {
        self.set_coefficient(name, value)
    }
}

impl TorqueLaw for TorsionSpring {
    #[inline(always)]
    fn torque(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut TwistHistory,
        dt: f64,
        d: &mut Dissipation,
    ) -> Vector3<f64> {
        let r = &self.0;
        let a12 = s.a12();
        let before = h.spring;
        let v_half = s.a12_half() * s.n_half.dot(&s.w_rel_half);
        let xi = before + v_half * dt;
        let v = a12 * s.n.dot(&s.w_rel);
        let gamma = r.gamma_of(s.m_red);
        let f0 = -r.k * xi - gamma * v;
        let limit = r.mu * normal.friction_load;
        d.viscous += gamma * v_half * v_half * dt;
        let f = if f0.abs() <= limit {
            h.spring = xi;
            h.sliding = false;
            f0
        } else {
            let f = limit.copysign(f0);
            h.spring = -(f + gamma * v) / r.k;
            h.sliding = true;
            // As for sliding: the spring's trapezoid work less its energy change.
            d.torsion += 0.5 * r.k * (before + h.spring) * (xi - h.spring);
            f
        };
        s.n * (a12 * f)
    }
}
