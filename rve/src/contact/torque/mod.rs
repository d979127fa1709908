//! Rolling and torsion resistance: torques from the relative rotation, added to both
//! particles. A scene without them uses [`NoTorque`] (`model = "none"`).

pub mod rolling;
pub mod torsion;

use super::error::ContactError;
use super::spec::{LawSpec, PartContext};
use super::{ContactState, NormalForce, Part};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub trait TorqueLaw: Part {
    /// Torque on i from the contact (the torque on j is its negative).
    fn torque(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut Self::History,
        dt: f64,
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
    fn torque(&self, _: &ContactState, _: &NormalForce, _: &mut (), _: f64) -> Vector3<f64> {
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
