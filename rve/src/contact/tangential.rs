//! Tangential (sliding) contact laws.

use super::{ContactState, NormalForce};
use nalgebra::Vector3;
use std::fmt::Debug;

pub trait TangentialLaw: Copy + Send + Sync + Debug + 'static {
    type History: Copy + Default + Send + Sync + Debug + PartialEq;
    /// Tangential force on i.
    fn force(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut Self::History,
        dt: f64,
    ) -> Vector3<f64>;
    fn energy(&self, h: &Self::History) -> f64;
    /// Whether the force at touching is non-zero (a tangential dashpot).
    fn jumps_at_touch(&self) -> bool {
        false
    }
}

/// No tangential force: zero-sized, removed by the compiler.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Frictionless;

impl TangentialLaw for Frictionless {
    type History = ();
    #[inline(always)]
    fn force(&self, _: &ContactState, _: &NormalForce, _: &mut (), _: f64) -> Vector3<f64> {
        Vector3::zeros()
    }
    fn energy(&self, _: &()) -> f64 {
        0.0
    }
}

/// Tangential spring-dashpot with static and dynamic Coulomb friction (Luding's lecture;
/// MercuryDPM's sliding friction), with `γ_t,eff = gamma + gamma_per_mass · m_red`.
///
/// The lecture's threshold is `μ_sd`: `μ_s` while the contact sticks, `μ_d` once it
/// slides, so that a sliding contact keeps sliding at exactly `μ_d f_n` until the test
/// force falls below `μ_d f_n`, and a sticking one holds until `μ_s f_n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoulombSpring {
    pub k: f64,
    pub gamma: f64,
    pub gamma_per_mass: f64,
    pub mu_static: f64,
    pub mu_dynamic: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpringHistory {
    /// Tangential spring ξ (elongation), kept in the tangent plane.
    pub spring: Vector3<f64>,
    pub sliding: bool,
}

impl TangentialLaw for CoulombSpring {
    type History = SpringHistory;

    #[inline(always)]
    fn force(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut SpringHistory,
        dt: f64,
    ) -> Vector3<f64> {
        // 1. Rotate the spring into the current tangent plane, keeping its length
        //    (objectivity: a rigid rotation of the pair does not stretch it).
        let xi = h.spring;
        let len2 = xi.norm_squared();
        let mut proj = xi - s.n * s.n.dot(&xi);
        let plen2 = proj.norm_squared();
        if plen2 > 0.0 {
            proj *= (len2 / plen2).sqrt();
        }
        // The increment over this step, with the half-step velocity that also moved the
        // positions, so the spring is the elongation at the end of the step.
        let xi = proj + s.vt_half * dt;
        let gamma = self.gamma + self.gamma_per_mass * s.m_red;
        // 2. Test force.
        let f0 = -xi * self.k - s.vt * gamma;
        let mu = if h.sliding {
            self.mu_dynamic
        } else {
            self.mu_static
        };
        let limit = mu * normal.friction_load;
        let f0n2 = f0.norm_squared();
        if f0n2 <= limit * limit {
            // 3. Stick.
            h.spring = xi;
            h.sliding = false;
            f0
        } else {
            // 4. Slide at the dynamic limit; reset the spring to match it.
            let ft = f0 * (self.mu_dynamic * normal.friction_load / f0n2.sqrt());
            h.spring = -(ft + s.vt * gamma) / self.k;
            h.sliding = true;
            ft
        }
    }

    fn energy(&self, h: &SpringHistory) -> f64 {
        0.5 * self.k * h.spring.norm_squared()
    }

    fn jumps_at_touch(&self) -> bool {
        self.gamma != 0.0 || self.gamma_per_mass != 0.0
    }
}
