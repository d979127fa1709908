//! Rolling resistance (Luding 2008; the seed lecture; MercuryDPM's
//! `RollingFrictionSpecies`): a spring-dashpot on the rolling velocity
//! `v_r = a12 n × (ω_i − ω_j)` with a Coulomb limit `μ_r` on the adhesion-augmented
//! normal load, the same algorithm as sliding friction. Its "force" f_r acts through
//! the torque `T_i = −a12 n × f_r` (`T_j = −T_i`), whose power `f_r · v_r` is never
//! positive for the dashpot or a sliding limit. Only ω_i − ω_j enters, so a rigid
//! rotation of the pair makes no torque (objectivity), and the spring is kept in the
//! tangent plane as it turns.
//!
//! Scene table `[contact.rolling] model = "coulomb"`: `friction` μ_r (default 0.1),
//! `stiffness_ratio` k_r/k_n (default 2/7), `damping_ratio` γ_r/γ_n (default 0). A stage
//! may change `friction`.

use super::super::error::{check, ContactError};
use super::super::spec::{LawSpec, PartContext};
use super::super::tangential::{limited_spring, SpringHistory};
use super::super::{ContactState, NormalForce, Part};
use super::TorqueLaw;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollingSpring {
    pub k: f64,
    pub gamma: f64,
    pub gamma_per_mass: f64,
    pub mu: f64,
}

impl Part for RollingSpring {
    type History = SpringHistory;

    fn energy(&self, _s: &ContactState, h: &SpringHistory) -> f64 {
        0.5 * self.k * h.spring.norm_squared()
    }

    fn coefficients(&self) -> &'static [(&'static str, &'static str)] {
        &[("friction", ">= 0, finite (μ_r)")]
    }

    fn set(&mut self, name: &str, value: f64) -> Result<(), ContactError> {
        check(
            value.is_finite() && value >= 0.0,
            "stage.contact.rolling",
            name,
            value,
            ">= 0, finite",
        )?;
        self.mu = value;
        Ok(())
    }
}

impl TorqueLaw for RollingSpring {
    #[inline(always)]
    fn torque(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut SpringHistory,
        dt: f64,
    ) -> Vector3<f64> {
        let a12 = s.a12();
        let v_half = s.n.cross(&s.w_rel_half) * a12;
        let v = s.n.cross(&s.w_rel) * a12;
        let gamma = self.gamma + self.gamma_per_mass * s.m_red;
        let limits = (self.mu, self.mu);
        let f = limited_spring(
            h,
            &s.n,
            &v_half,
            &v,
            dt,
            self.k,
            gamma,
            limits,
            normal.friction_load,
        );
        -s.n.cross(&f) * a12
    }
}

/// `[contact.rolling] model = "coulomb"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RollingSpringSpec {
    pub friction: f64,
    pub stiffness_ratio: f64,
    pub damping_ratio: f64,
}

impl Default for RollingSpringSpec {
    fn default() -> Self {
        RollingSpringSpec {
            friction: 0.1,
            stiffness_ratio: 2.0 / 7.0,
            damping_ratio: 0.0,
        }
    }
}

/// The checks of a rolling or torsion table: μ ≥ 0, k ratio > 0, damping ratio ≥ 0.
pub(super) fn validate_resistance(
    table: &str,
    friction: f64,
    stiffness_ratio: f64,
    damping_ratio: f64,
) -> Result<(), ContactError> {
    check(
        friction.is_finite() && friction >= 0.0,
        table,
        "friction",
        friction,
        ">= 0, finite",
    )?;
    check(
        stiffness_ratio.is_finite() && stiffness_ratio > 0.0,
        table,
        "stiffness_ratio",
        stiffness_ratio,
        "> 0 (of the normal stiffness scale)",
    )?;
    check(
        damping_ratio.is_finite() && damping_ratio >= 0.0,
        table,
        "damping_ratio",
        damping_ratio,
        ">= 0",
    )
}

impl LawSpec for RollingSpringSpec {
    type Law = RollingSpring;
    type Context = PartContext;

    fn validate(&self, table: &str) -> Result<(), ContactError> {
        validate_resistance(
            table,
            self.friction,
            self.stiffness_ratio,
            self.damping_ratio,
        )
    }

    fn build(&self, ctx: &PartContext) -> RollingSpring {
        let d = ctx.normal.dashpot.scaled(self.damping_ratio);
        RollingSpring {
            k: self.stiffness_ratio * ctx.normal.stiffness,
            gamma: d.gamma,
            gamma_per_mass: d.gamma_per_mass,
            mu: self.friction,
        }
    }
}
