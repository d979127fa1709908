//! Normal contact laws.

use super::ContactState;
use std::fmt::Debug;

/// The normal part's answer: the repulsive force magnitude along `n` and the load that
/// limits friction (the normal force itself, or the force plus the adhesive part for
/// adhesive laws, as in Luding 2008).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NormalForce {
    pub force: f64,
    pub friction_load: f64,
}

pub trait NormalLaw: Copy + Send + Sync + Debug + 'static {
    type History: Copy + Default + Send + Sync + Debug + PartialEq;
    fn force(&self, s: &ContactState, h: &mut Self::History) -> NormalForce;
    fn energy(&self, s: &ContactState, h: &Self::History) -> f64;
    /// Binary collision duration at approach speed `speed`.
    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64;
    /// Whether the force at δ → 0⁺ is non-zero (a dashpot that does not vanish there).
    fn jumps_at_touch(&self) -> bool;
}

/// Linear spring-dashpot, `f_n = k δ + γ_eff δ̇` with `γ_eff = gamma + gamma_per_mass · m_red`.
///
/// `gamma` is Luding's and MercuryDPM's constant dashpot (restitution then depends on the
/// pair's mass); `gamma_per_mass` is LAMMPS' `gran/hooke` form (`m_eff γ_n`, the same
/// restitution for every pair). The contact ends when δ returns to zero; the attractive
/// dashpot force just before that is not clipped (Luding's and MercuryDPM's convention,
/// `shared/reference/contact_laws.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSpringDashpot {
    pub k: f64,
    pub gamma: f64,
    pub gamma_per_mass: f64,
}

impl LinearSpringDashpot {
    /// MercuryDPM's `setCollisionTimeAndRestitutionCoefficient` for a pair of reduced
    /// mass `m_red`: `η0 = −ln e / t_c`, `k = m_red [(π/t_c)² + η0²]`, `γ = 2 m_red η0`.
    pub fn from_contact_time(t_c: f64, restitution: f64, m_red: f64) -> Self {
        let eta0 = -restitution.ln() / t_c;
        let w = std::f64::consts::PI / t_c;
        Self {
            k: m_red * (w * w + eta0 * eta0),
            gamma: 2.0 * m_red * eta0,
            gamma_per_mass: 0.0,
        }
    }

    /// Stiffness `k` and the restitution `e` of every pair: LAMMPS' per-mass dashpot
    /// `γ_per_mass = 2 η0` with `η0 = −ln e · ω0 / sqrt(π² + ln² e)`, `ω0² = k/m_ref`,
    /// which gives the restitution `e` exactly for a pair of reduced mass `m_ref`.
    pub fn with_restitution(k: f64, restitution: f64, m_ref: f64) -> Self {
        let w0 = (k / m_ref).sqrt();
        let l = -restitution.ln();
        let eta0 = l * w0 / (std::f64::consts::PI.powi(2) + l * l).sqrt();
        Self {
            k,
            gamma: 0.0,
            gamma_per_mass: 2.0 * eta0,
        }
    }

    /// The effective dashpot `γ + γ_per_mass · m_red`.
    pub fn damping(&self, m_red: f64) -> f64 {
        self.gamma + self.gamma_per_mass * m_red
    }

    /// The pair's damped oscillator: `(ω0, η0, ω)` with `ω0² = k/m_red`,
    /// `η0 = γ_eff/(2 m_red)`, `ω² = ω0² − η0²`. `None` when overdamped.
    pub fn oscillator(&self, m_red: f64) -> Option<(f64, f64, f64)> {
        let w0sq = self.k / m_red;
        let eta0 = self.damping(m_red) / (2.0 * m_red);
        let wsq = w0sq - eta0 * eta0;
        (wsq > 0.0).then(|| (w0sq.sqrt(), eta0, wsq.sqrt()))
    }

    /// Analytic duration, restitution and maximum overlap of a binary collision
    /// (`contact_laws.md`, linear spring-dashpot). `None` when overdamped.
    pub fn analytic(&self, m_red: f64, speed: f64) -> Option<(f64, f64, f64)> {
        let (w0, eta0, w) = self.oscillator(m_red)?;
        let t_c = std::f64::consts::PI / w;
        let e = (-eta0 * t_c).exp();
        let dmax = if eta0 > 0.0 {
            speed / w0 * (-(eta0 / w) * (w / eta0).atan()).exp()
        } else {
            speed / w0
        };
        Some((t_c, e, dmax))
    }
}

impl NormalLaw for LinearSpringDashpot {
    type History = ();

    #[inline(always)]
    fn force(&self, s: &ContactState, _: &mut ()) -> NormalForce {
        let f = self.k * s.overlap + self.damping(s.m_red) * s.overlap_rate;
        NormalForce {
            force: f,
            friction_load: f.max(0.0),
        }
    }

    fn energy(&self, s: &ContactState, _: &()) -> f64 {
        0.5 * self.k * s.overlap * s.overlap
    }

    fn contact_time(&self, m_red: f64, _r_eff: f64, speed: f64) -> f64 {
        match self.analytic(m_red, speed) {
            Some((t_c, _, _)) => t_c,
            // Overdamped: the elastic half period is still the time scale to resolve.
            None => std::f64::consts::PI * (m_red / self.k).sqrt(),
        }
    }

    fn jumps_at_touch(&self) -> bool {
        self.gamma != 0.0 || self.gamma_per_mass != 0.0
    }
}

/// Damped Hertz as in MercuryDPM: `f = k(δ) δ + D sqrt(m* k(δ)) δ̇`,
/// `k(δ) = (4/3) E* sqrt(R* δ)`, `D = sqrt(5 ln²e / (ln²e + π²))`.
/// Its restitution is only approximately `e` (within about 1e-2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hertz {
    /// Effective modulus E*, `1/E* = (1−ν1²)/E1 + (1−ν2²)/E2`.
    pub e_star: f64,
    pub damping: f64,
}

impl Hertz {
    /// Identical materials of Young's modulus `youngs` and Poisson ratio `poisson`.
    pub fn new(youngs: f64, poisson: f64, restitution: f64) -> Self {
        let e_star = youngs / (2.0 * (1.0 - poisson * poisson));
        Self {
            e_star,
            damping: Self::damping_for(restitution),
        }
    }

    pub fn damping_for(restitution: f64) -> f64 {
        let l = restitution.ln();
        let pi2 = std::f64::consts::PI * std::f64::consts::PI;
        (5.0 * l * l / (l * l + pi2)).sqrt()
    }

    /// Elastic Hertz: (t_c, δ_max) of a binary collision (`contact_laws.md`).
    pub fn analytic(&self, m_red: f64, r_eff: f64, speed: f64) -> (f64, f64) {
        let dmax = (15.0 * m_red * speed * speed / (16.0 * self.e_star * r_eff.sqrt())).powf(0.4);
        (2.943_28 * dmax / speed, dmax)
    }
}

impl NormalLaw for Hertz {
    type History = ();

    #[inline(always)]
    fn force(&self, s: &ContactState, _: &mut ()) -> NormalForce {
        let d = s.overlap.max(0.0);
        let stiffness = 4.0 / 3.0 * self.e_star * (s.r_eff * d).sqrt();
        let f = stiffness * d + self.damping * (s.m_red * stiffness).sqrt() * s.overlap_rate;
        NormalForce {
            force: f,
            friction_load: f.max(0.0),
        }
    }

    fn energy(&self, s: &ContactState, _: &()) -> f64 {
        let d = s.overlap.max(0.0);
        8.0 / 15.0 * self.e_star * s.r_eff.sqrt() * d.powf(2.5)
    }

    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64 {
        self.analytic(m_red, r_eff, speed).0
    }

    /// The dashpot `D sqrt(m* k(δ)) δ̇` vanishes with δ^{1/4}: no jump.
    fn jumps_at_touch(&self) -> bool {
        false
    }
}
