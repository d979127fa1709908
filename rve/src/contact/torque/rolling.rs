//! Rolling resistance (Luding 2008; the seed lecture; MercuryDPM's
//! `RollingFrictionSpecies`): a spring-dashpot on the rolling velocity
//! `v_r = a12 n × (ω_i − ω_j)` with a Coulomb limit `μ_r` on the adhesion-augmented
//! normal load, the same algorithm as sliding friction. Its "force" f_r acts through
//! the torque `T_i = −a12 n × f_r` (`T_j = −T_i`), whose power `f_r · v_r` is never
//! positive for the dashpot or a sliding limit. Only ω_i − ω_j enters, so a rigid
//! rotation of the pair makes no torque (objectivity), and the spring is kept in the
//! tangent plane as it turns.
//!
//! Scene table `[contact.rolling] model = "coulomb"` ([`ResistanceSpec`]); a stage may
//! change `friction`.

use super::super::error::ContactError;
use super::super::spec::{LawSpec, PartContext};
use super::super::tangential::{limited_spring, SpringHistory};
use super::super::{ContactState, Dissipation, NormalForce, Part};
use super::{resistance_law, Resistance, ResistanceSpec, TorqueLaw};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollingSpring(pub Resistance);

/// `[contact.rolling] model = "coulomb"`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(transparent)]
pub struct RollingSpringSpec(pub ResistanceSpec);

resistance_law!(RollingSpring, RollingSpringSpec, "stage.contact.rolling");

impl Part for RollingSpring {
    type History = SpringHistory;

    fn energy(&self, _s: &ContactState, h: &SpringHistory) -> f64 {
        0.5 * self.0.k * h.spring.norm_squared()
    }

    fn coefficients(&self) -> &'static [(&'static str, &'static str)] {
        Resistance::COEFFICIENTS
    }

    fn set(&mut self, name: &str, value: f64) -> Result<(), ContactError> {
        self.set_coefficient(name, value)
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
        d: &mut Dissipation,
    ) -> Vector3<f64> {
        let r = &self.0;
        let a12 = s.a12();
        let v_half = s.n_half.cross(&s.w_rel_half) * s.a12_half();
        let v = s.n.cross(&s.w_rel) * a12;
        let limits = (r.mu, r.mu);
        let gamma = r.gamma_of(s.m_red);
        let step = limited_spring(
            h,
            &s.n,
            &v_half,
            &v,
            dt,
            r.k,
            gamma,
            limits,
            normal.friction_load,
        );
        d.viscous += step.viscous;
        d.rolling += step.slip;
        -s.n.cross(&step.force) * a12
    }
}
