//! Torsion resistance (Luding 2008; the seed lecture; MercuryDPM's
//! `TorsionFrictionSpecies`): a spring-dashpot on the torsion velocity
//! `v_o = a12 n · (ω_i − ω_j)` with a Coulomb limit `μ_o` on the adhesion-augmented
//! normal load. Its "force" f_o acts through the torque `T_i = a12 f_o n`
//! (`T_j = −T_i`), power `f_o v_o`. Only ω_i − ω_j along n enters: a rigid rotation of
//! the pair makes no torque.
//!
//! Scene table `[contact.torsion] model = "coulomb"`: `friction` μ_o (default 0.1),
//! `stiffness_ratio` k_o/k_n (default 2/7), `damping_ratio` γ_o/γ_n (default 0). A stage
//! may change `friction`.

use super::super::error::{check, ContactError};
use super::super::spec::{LawSpec, PartContext};
use super::super::{ContactState, NormalForce, Part};
use super::rolling::validate_resistance;
use super::TorqueLaw;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorsionSpring {
    pub k: f64,
    pub gamma: f64,
    pub gamma_per_mass: f64,
    pub mu: f64,
}

/// The torsion spring ξ_o (a twist length along n) and whether it slips.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TwistHistory {
    pub spring: f64,
    pub sliding: bool,
}

impl Part for TorsionSpring {
    type History = TwistHistory;

    fn energy(&self, _s: &ContactState, h: &TwistHistory) -> f64 {
        0.5 * self.k * h.spring * h.spring
    }

    fn coefficients(&self) -> &'static [(&'static str, &'static str)] {
        &[("friction", ">= 0, finite (μ_o)")]
    }

    fn set(&mut self, name: &str, value: f64) -> Result<(), ContactError> {
        check(
            value.is_finite() && value >= 0.0,
            "stage.contact.torsion",
            name,
            value,
            ">= 0, finite",
        )?;
        self.mu = value;
        Ok(())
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
    ) -> Vector3<f64> {
        let a12 = s.a12();
        let xi = h.spring + a12 * s.n.dot(&s.w_rel_half) * dt;
        let v = a12 * s.n.dot(&s.w_rel);
        let gamma = self.gamma + self.gamma_per_mass * s.m_red;
        let f0 = -self.k * xi - gamma * v;
        let limit = self.mu * normal.friction_load;
        let f = if f0.abs() <= limit {
            h.spring = xi;
            h.sliding = false;
            f0
        } else {
            let f = limit.copysign(f0);
            h.spring = -(f + gamma * v) / self.k;
            h.sliding = true;
            f
        };
        s.n * (a12 * f)
    }
}

/// `[contact.torsion] model = "coulomb"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TorsionSpringSpec {
    pub friction: f64,
    pub stiffness_ratio: f64,
    pub damping_ratio: f64,
}

impl Default for TorsionSpringSpec {
    fn default() -> Self {
        TorsionSpringSpec {
            friction: 0.1,
            stiffness_ratio: 2.0 / 7.0,
            damping_ratio: 0.0,
        }
    }
}

impl LawSpec for TorsionSpringSpec {
    type Law = TorsionSpring;
    type Context = PartContext;

    fn validate(&self, table: &str) -> Result<(), ContactError> {
        validate_resistance(
            table,
            self.friction,
            self.stiffness_ratio,
            self.damping_ratio,
        )
    }

    fn build(&self, ctx: &PartContext) -> TorsionSpring {
        let d = ctx.normal.dashpot.scaled(self.damping_ratio);
        TorsionSpring {
            k: self.stiffness_ratio * ctx.normal.stiffness,
            gamma: d.gamma,
            gamma_per_mass: d.gamma_per_mass,
            mu: self.friction,
        }
    }
}
