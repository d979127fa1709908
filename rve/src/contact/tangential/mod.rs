//! Tangential (sliding) contact laws, one file each with its spec.

mod coulomb;

pub(crate) use coulomb::limited_spring;
pub use coulomb::{CoulombSpec, CoulombSpring, SpringHistory};

use super::error::ContactError;
use super::spec::{LawSpec, PartContext};
use super::{ContactState, Dissipation, NormalForce, NormalLaw, Part};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub trait TangentialLaw: Part {
    /// Tangential force on i; what its dashpot and sliding dissipated over the step is
    /// added to `d`.
    fn force(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut Self::History,
        dt: f64,
        d: &mut Dissipation,
    ) -> Vector3<f64>;

    /// Tangential restitution of a two-sphere collision with normal law `normal`, where
    /// a closed form exists.
    fn restitution_closed_form<N: NormalLaw>(
        &self,
        _normal: &N,
        _m_red: f64,
        _v_n: f64,
        _v_t: f64,
    ) -> Option<f64> {
        None
    }
}

/// No tangential force (`model = "none"`): zero-sized, removed by the compiler.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Frictionless {}

impl Part for Frictionless {
    type History = ();
}

impl TangentialLaw for Frictionless {
    #[inline(always)]
    fn force(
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

impl LawSpec for Frictionless {
    type Law = Frictionless;
    type Context = PartContext;

    fn validate(&self, _table: &str) -> Result<(), ContactError> {
        Ok(())
    }

    fn build(&self, _: &PartContext) -> Frictionless {
        *self
    }
}
