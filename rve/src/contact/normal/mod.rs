//! Normal contact laws, one file each with its spec.

mod hertz;
pub mod hysteretic;
mod linear;
pub mod sinter;

pub use hertz::{Hertz, HertzSpec};
pub use linear::{LinearSpec, LinearSpringDashpot};

use super::spec::{ClosedForm, MeanPair, Scale};
use super::{ContactState, Dissipation, Part};

/// The normal part's answer: the repulsive force magnitude along `n` and the load that
/// limits friction (the normal force itself, or the force plus the adhesive part for
/// adhesive laws, as in Luding 2008).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NormalForce {
    pub force: f64,
    pub friction_load: f64,
}

pub trait NormalLaw: Part {
    /// The normal force; `dt` is the time the history advances by (zero for an
    /// evaluation that must not change it, the fraction of a step spent in contact on
    /// the step of touching). What the dashpot and any plastic flow dissipated over
    /// the step is added to `d`.
    fn force(
        &self,
        s: &ContactState,
        h: &mut Self::History,
        dt: f64,
        d: &mut Dissipation,
    ) -> NormalForce;

    /// Binary collision duration at approach speed `speed`.
    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64;

    /// Stiffness and dashpot of the mean pair: the time-step and servo scale, and what
    /// the other parts' ratios refer to.
    fn scale(&self, pair: &MeanPair) -> Scale;

    /// How far beyond touching a contact still acts (see `ContactLaw::reach`).
    #[inline(always)]
    fn reach(&self, _radius_i: f64, _radius_j: f64, _h: &Self::History) -> f64 {
        0.0
    }

    /// The force of a pair apart by the gap −δ > 0 within [`NormalLaw::reach`] (zero for
    /// laws that end at touching; the kernel asks only laws with a reach).
    #[inline(always)]
    fn gap_force(&self, _s: &ContactState, _h: &mut Self::History) -> f64 {
        0.0
    }

    /// The largest reach of any pair with radii up to `max_radius`.
    fn max_reach(&self, _max_radius: f64) -> f64 {
        0.0
    }

    /// Closed forms of the normal collision (duration, restitution, maximum overlap).
    fn closed_form(&self, _m_red: f64, _r_eff: f64, _speed: f64) -> ClosedForm {
        ClosedForm::default()
    }

    /// `(k, γ_eff)` of a linear spring-dashpot law for the pair of reduced mass
    /// `m_red`, where the law is one: the tangential closed forms need it.
    fn linear_oscillator(&self, _m_red: f64) -> Option<(f64, f64)> {
        None
    }
}
