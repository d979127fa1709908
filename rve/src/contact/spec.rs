//! What a law's spec needs to build the law: the mean pair of the scene and, for the
//! parts after the normal one, the normal law's scales.

use super::error::ContactError;

/// The reference pair a law is built for: two spheres of the scene's mean radius and
/// density (restitution is set for it, stiffness scales are quoted for it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanPair {
    /// Radius of each sphere.
    pub radius: f64,
    /// Reduced mass m/2.
    pub m_red: f64,
    /// Effective radius r/2.
    pub r_eff: f64,
}

impl MeanPair {
    /// Two identical spheres of radius `radius` and density `density`.
    pub fn of_spheres(radius: f64, density: f64) -> MeanPair {
        let m = grainlaw_cg::sphere_mass(density, radius);
        MeanPair {
            radius,
            m_red: 0.5 * m,
            r_eff: 0.5 * radius,
        }
    }
}

/// A dashpot `γ + γ_per_mass · m_red` (Luding's and MercuryDPM's constant form, and
/// LAMMPS' per-mass form).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dashpot {
    pub gamma: f64,
    pub gamma_per_mass: f64,
}

impl Dashpot {
    pub fn of(&self, m_red: f64) -> f64 {
        self.gamma + self.gamma_per_mass * m_red
    }

    pub fn scaled(&self, ratio: f64) -> Dashpot {
        Dashpot {
            gamma: ratio * self.gamma,
            gamma_per_mass: ratio * self.gamma_per_mass,
        }
    }
}

/// The normal law's scales at the mean pair, which the other parts are given relative
/// to (k_t = ratio · k_n, γ_t = ratio · γ_n).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Normal stiffness (the tangent stiffness for non-linear laws).
    pub stiffness: f64,
    /// Normal dashpot.
    pub dashpot: Dashpot,
}

/// What a tangential, rolling or torsion spec is built from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PartContext {
    pub pair: MeanPair,
    pub normal: Scale,
}

/// A scene's table for one part: it validates its own fields and builds the law.
/// `Context` is [`MeanPair`] for the normal part and [`PartContext`] for the others.
pub trait LawSpec {
    type Law;
    type Context;
    /// Every check of the table's fields; `table` names it in messages
    /// (`contact.normal`).
    fn validate(&self, table: &str) -> Result<(), ContactError>;
    fn build(&self, ctx: &Self::Context) -> Self::Law;
}

/// Closed forms of a two-sphere collision (`None` where none exists).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct ClosedForm {
    pub contact_duration: Option<f64>,
    pub restitution: Option<f64>,
    pub max_overlap: Option<f64>,
    /// The overlap where the normal force first vanishes on unloading (the plastic
    /// overlap of a plastic law).
    pub zero_force_overlap: Option<f64>,
    pub tangential_restitution: Option<f64>,
}
