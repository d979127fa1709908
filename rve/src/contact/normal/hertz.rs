//! Damped Hertz (MercuryDPM's `HertzianViscoelasticNormalSpecies`).
//!
//! Scene table `[contact.normal] model = "hertz"`: `youngs` E (default 1e7), `poisson`
//! ν (default 0.3), `restitution` e (default 0.5, reached to about 1e-2).

use super::super::error::{check, positive, ContactError};
use super::super::spec::{ClosedForm, Dashpot, LawSpec, MeanPair, Scale};
use super::super::{ContactState, Dissipation, Part};
use super::{NormalForce, NormalLaw};
use serde::{Deserialize, Serialize};

/// Damped Hertz as in MercuryDPM: `f = k(δ) δ + D sqrt(m* k(δ)) δ̇`,
/// `k(δ) = (4/3) E* sqrt(R* δ)`, `D = sqrt(5 ln²e / (ln²e + π²))`.
/// Its restitution is only approximately `e` (within about 1e-2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hertz {
    /// Effective modulus E*, `1/E* = (1−ν1²)/E1 + (1−ν2²)/E2`.
    pub e_star: f64,
    pub damping: f64,
    /// The restitution `damping` was set for (the target the law reaches to ~1e-2).
    pub restitution: f64,
}

impl Hertz {
    /// Identical materials of Young's modulus `youngs` and Poisson ratio `poisson`.
    pub fn new(youngs: f64, poisson: f64, restitution: f64) -> Self {
        let e_star = youngs / (2.0 * (1.0 - poisson * poisson));
        Self {
            e_star,
            damping: Self::damping_for(restitution),
            restitution,
        }
    }

    pub fn damping_for(restitution: f64) -> f64 {
        let l = restitution.ln();
        let pi2 = std::f64::consts::PI * std::f64::consts::PI;
        (5.0 * l * l / (l * l + pi2)).sqrt()
    }

    /// Elastic Hertz: (t_c, δ_max) of a binary collision,
    /// δ_max = (15 m* v² / (16 E* sqrt(R*)))^{2/5}, t_c = 2.94328 δ_max / v.
    pub fn analytic(&self, m_red: f64, r_eff: f64, speed: f64) -> (f64, f64) {
        let dmax = (15.0 * m_red * speed * speed / (16.0 * self.e_star * r_eff.sqrt())).powf(0.4);
        (2.943_28 * dmax / speed, dmax)
    }
}

impl Part for Hertz {
    type History = ();

    fn energy(&self, s: &ContactState, _: &()) -> f64 {
        let d = s.overlap.max(0.0);
        8.0 / 15.0 * self.e_star * s.r_eff.sqrt() * d.powf(2.5)
    }

    /// The dashpot `D sqrt(m* k(δ)) δ̇` vanishes with δ^{1/4}: no jump.
    fn jumps_at_touch(&self) -> bool {
        false
    }

    fn viscous(&self) -> bool {
        self.damping != 0.0
    }
}

impl NormalLaw for Hertz {
    #[inline(always)]
    fn force(&self, s: &ContactState, _: &mut (), dt: f64, dis: &mut Dissipation) -> NormalForce {
        let d = s.overlap.max(0.0);
        let stiffness = 4.0 / 3.0 * self.e_star * (s.r_eff * d).sqrt();
        let dashpot = self.damping * (s.m_red * stiffness).sqrt() * s.overlap_rate;
        let f = stiffness * d + dashpot;
        if self.damping != 0.0 {
            // The dashpot's account: γ(δ) ∝ δ^{1/4} averaged over the step's two ends
            // (the trapezoid of the kicks; γ at the half step instead is a midpoint
            // rule, which γ's unbounded derivative at touching makes first order).
            let prev = s.overlap_prev();
            let stiffness_prev = 4.0 / 3.0 * self.e_star * (s.r_eff * prev).sqrt();
            let gamma = 0.5
                * self.damping
                * ((s.m_red * stiffness).sqrt() + (s.m_red * stiffness_prev).sqrt());
            dis.viscous += gamma * s.overlap_rate_half * s.overlap_rate_half * dt;
        }
        NormalForce {
            force: f,
            friction_load: f.max(0.0),
        }
    }

    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64 {
        self.analytic(m_red, r_eff, speed).0
    }

    /// The tangent stiffness dF/dδ = 2 E* sqrt(R* δ) at δ = 1 % of the mean radius (a
    /// typical overlap of a dense packing), and the dashpot D sqrt(m* k) there.
    fn scale(&self, pair: &MeanPair) -> Scale {
        let stiffness = 2.0 * self.e_star * (pair.r_eff * 0.01 * pair.radius).sqrt();
        Scale {
            stiffness,
            dashpot: Dashpot {
                gamma: self.damping * (pair.m_red * stiffness).sqrt(),
                gamma_per_mass: 0.0,
            },
        }
    }

    fn closed_form(&self, m_red: f64, r_eff: f64, speed: f64) -> ClosedForm {
        let (t_c, dmax) = self.analytic(m_red, r_eff, speed);
        let elastic = self.damping == 0.0;
        ClosedForm {
            contact_duration: elastic.then_some(t_c),
            max_overlap: elastic.then_some(dmax),
            // Damped Hertz has no closed-form restitution: the target e, which the law
            // reaches to about 1e-2.
            restitution: Some(self.restitution),
            zero_force_overlap: elastic.then_some(0.0),
            tangential_restitution: None,
        }
    }
}

/// `[contact.normal] model = "hertz"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HertzSpec {
    pub youngs: f64,
    pub poisson: f64,
    pub restitution: f64,
}

impl Default for HertzSpec {
    fn default() -> Self {
        HertzSpec {
            youngs: 1e7,
            poisson: 0.3,
            restitution: 0.5,
        }
    }
}

impl LawSpec for HertzSpec {
    type Law = Hertz;
    type Context = MeanPair;

    fn validate(&self, table: &str) -> Result<(), ContactError> {
        positive(table, "youngs", self.youngs)?;
        check(
            self.poisson.is_finite() && (-1.0..0.5).contains(&self.poisson),
            table,
            "poisson",
            self.poisson,
            "-1 ..< 0.5",
        )?;
        check(
            self.restitution.is_finite() && self.restitution > 0.0 && self.restitution <= 1.0,
            table,
            "restitution",
            self.restitution,
            "0 < e <= 1",
        )
    }

    fn build(&self, _pair: &MeanPair) -> Hertz {
        Hertz::new(self.youngs, self.poisson, self.restitution)
    }
}
