//! Rolling and torsion resistance: torques from the relative rotation, added to both
//! particles. A scene without them uses [`NoTorque`] (`model = "none"`).

pub mod rolling;
pub mod torsion;

use super::error::{check, ContactError};
use super::spec::{LawSpec, PartContext};
use super::{ContactState, Dissipation, NormalForce, Part};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub trait TorqueLaw: Part {
    /// Torque on i from the contact (the torque on j is its negative); what its dashpot
    /// and Coulomb limit dissipated over the step is added to `d`.
    fn torque(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut Self::History,
        dt: f64,
        d: &mut Dissipation,
    ) -> Vector3<f64>;
}

/// No rolling or torsion resistance: zero-sized, removed by the compiler.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NoTorque {}

impl Part for NoTorque {
    type History = ();
}

impl TorqueLaw for NoTorque {
    #[inline(always)]
    fn torque(
        &self,
        _: &ContactState,
        _: &NormalForce,
        _: &mut (),
        _: f64,
        _: &mut Dissipation,
    ) -> Vector3<f64> {
        Vector3::zeros()
    }
}

impl LawSpec for NoTorque {
    type Law = NoTorque;
    type Context = PartContext;

    fn validate(&self, _table: &str) -> Result<(), ContactError> {
        Ok(())
    }

    fn build(&self, _: &PartContext) -> NoTorque {
        *self
    }
}

/// The coefficients rolling and torsion resistance share: a spring k, a dashpot
/// γ + γ_per_mass m_red and a Coulomb limit μ on the adhesion-augmented normal load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resistance {
    pub k: f64,
    pub gamma: f64,
    pub gamma_per_mass: f64,
    pub mu: f64,
}

impl Resistance {
    /// The dashpot of a pair of reduced mass `m_red`.
    #[inline(always)]
    pub fn gamma_of(&self, m_red: f64) -> f64 {
        self.gamma + self.gamma_per_mass * m_red
    }

    /// The coefficient a stage may change: μ.
    pub const COEFFICIENTS: &'static [(&'static str, &'static str)] =
        &[("friction", ">= 0, finite")];

    fn set_friction(&mut self, table: &str, name: &str, value: f64) -> Result<(), ContactError> {
        check(
            value.is_finite() && value >= 0.0,
            table,
            name,
            value,
            ">= 0, finite",
        )?;
        self.mu = value;
        Ok(())
    }
}

/// `[contact.rolling]` and `[contact.torsion]` with `model = "coulomb"`: `friction` μ
/// (default 0.1), `stiffness_ratio` k/k_n (default 2/7), `damping_ratio` γ/γ_n
/// (default 0).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ResistanceSpec {
    pub friction: f64,
    pub stiffness_ratio: f64,
    pub damping_ratio: f64,
}

impl Default for ResistanceSpec {
    fn default() -> Self {
        ResistanceSpec {
            friction: 0.1,
            stiffness_ratio: 2.0 / 7.0,
            damping_ratio: 0.0,
        }
    }
}

impl ResistanceSpec {
    fn validate(&self, table: &str) -> Result<(), ContactError> {
        let f = self.friction;
        check(
            f.is_finite() && f >= 0.0,
            table,
            "friction",
            f,
            ">= 0, finite",
        )?;
        let k = self.stiffness_ratio;
        check(
            k.is_finite() && k > 0.0,
            table,
            "stiffness_ratio",
            k,
            "> 0 (of the normal stiffness scale)",
        )?;
        let d = self.damping_ratio;
        check(d.is_finite() && d >= 0.0, table, "damping_ratio", d, ">= 0")
    }

    fn resistance(&self, ctx: &PartContext) -> Resistance {
        let d = ctx.normal.dashpot.scaled(self.damping_ratio);
        Resistance {
            k: self.stiffness_ratio * ctx.normal.stiffness,
            gamma: d.gamma,
            gamma_per_mass: d.gamma_per_mass,
            mu: self.friction,
        }
    }
}

/// A rolling or torsion law: its [`Resistance`] and how its spec builds it.
macro_rules! resistance_law {
    ($law:ident, $spec:ident, $table:literal) => {
        impl LawSpec for $spec {
            type Law = $law;
            type Context = PartContext;

            fn validate(&self, table: &str) -> Result<(), ContactError> {
                self.0.validate(table)
            }

            fn build(&self, ctx: &PartContext) -> $law {
                $law(self.0.resistance(ctx))
            }
        }

        impl $law {
            pub(super) fn set_coefficient(
                &mut self,
                name: &str,
                value: f64,
            ) -> Result<(), ContactError> {
                self.0.set_friction($table, name, value)
            }
        }
    };
}
pub(super) use resistance_law;
