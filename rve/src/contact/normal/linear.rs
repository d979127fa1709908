//! The linear spring-dashpot (Luding's lecture; LAMMPS `gran/hooke`; MercuryDPM's
//! `LinearViscoelasticNormalSpecies`).
//!
//! Scene table `[contact.normal] model = "linear"`:
//! - `stiffness` k_n (default 1e5), or `contact_time` t_c of the mean pair (with the
//!   restitution: MercuryDPM's parameterisation), not both;
//! - the dashpot, one of `restitution` e of the mean pair (default 0.5), `damping` γ
//!   (constant) or `damping_per_mass` γ/m_red (LAMMPS' form).

use super::super::error::{check, positive, ContactError};
use super::super::spec::{ClosedForm, Dashpot, LawSpec, MeanPair, Scale};
use super::super::{ContactState, Dissipation, Part};
use super::{NormalForce, NormalLaw};
use serde::{Deserialize, Serialize};

/// Linear spring-dashpot, `f_n = k δ + γ_eff δ̇` with `γ_eff = gamma + gamma_per_mass · m_red`.
///
/// `gamma` is Luding's and MercuryDPM's constant dashpot (restitution then depends on the
/// pair's mass); `gamma_per_mass` is LAMMPS' `gran/hooke` form (`m_eff γ_n`, the same
/// restitution for every pair). The contact ends when δ returns to zero; the attractive
/// dashpot force just before that is not clipped (Luding's and MercuryDPM's convention).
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
    /// (t_c = π/ω, e = exp(−η0 t_c), δ_max = v/ω0 exp(−(η0/ω) atan(ω/η0))).
    /// `None` when overdamped.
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

impl Part for LinearSpringDashpot {
    type History = ();

    fn energy(&self, s: &ContactState, _: &()) -> f64 {
        let d = s.overlap.max(0.0);
        0.5 * self.k * d * d
    }

    fn jumps_at_touch(&self) -> bool {
        self.gamma != 0.0 || self.gamma_per_mass != 0.0
    }
}

impl NormalLaw for LinearSpringDashpot {
    #[inline(always)]
    fn force(&self, s: &ContactState, _: &mut (), dt: f64, d: &mut Dissipation) -> NormalForce {
        let gamma = self.damping(s.m_red);
        let dashpot = gamma * s.overlap_rate;
        let f = self.k * s.overlap + dashpot;
        d.viscous += gamma * s.overlap_rate_half * s.overlap_rate_half * dt;
        NormalForce {
            force: f,
            friction_load: f.max(0.0),
        }
    }

    fn contact_time(&self, m_red: f64, _r_eff: f64, speed: f64) -> f64 {
        match self.analytic(m_red, speed) {
            Some((t_c, _, _)) => t_c,
            // Overdamped: the elastic half period is still the time scale to resolve.
            None => std::f64::consts::PI * (m_red / self.k).sqrt(),
        }
    }

    fn scale(&self, _pair: &MeanPair) -> Scale {
        Scale {
            stiffness: self.k,
            dashpot: Dashpot {
                gamma: self.gamma,
                gamma_per_mass: self.gamma_per_mass,
            },
        }
    }

    fn closed_form(&self, m_red: f64, _r_eff: f64, speed: f64) -> ClosedForm {
        match self.analytic(m_red, speed) {
            Some((t_c, e, dmax)) => ClosedForm {
                contact_duration: Some(t_c),
                restitution: Some(e),
                max_overlap: Some(dmax),
                // Without a dashpot the force vanishes only at parting.
                zero_force_overlap: (self.damping(m_red) == 0.0).then_some(0.0),
                tangential_restitution: None,
            },
            None => ClosedForm::default(),
        }
    }

    fn linear_oscillator(&self, m_red: f64) -> Option<(f64, f64)> {
        Some((self.k, self.damping(m_red)))
    }
}

/// `[contact.normal] model = "linear"`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinearSpec {
    /// k_n; default 1e5 (unless `contact_time` is given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// Contact duration of the mean pair; sets k_n with the restitution.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_time: Option<f64>,
    /// Restitution of the mean pair (default 0.5 when no dashpot is given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub restitution: Option<f64>,
    /// A constant dashpot γ.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    /// LAMMPS' per-mass dashpot γ/m_red.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_per_mass: Option<f64>,
}

/// The default normal stiffness (reduced units of the LAMMPS benchmark).
pub const DEFAULT_STIFFNESS: f64 = 1e5;
/// The default restitution of the mean pair.
pub const DEFAULT_RESTITUTION: f64 = 0.5;

impl LawSpec for LinearSpec {
    type Law = LinearSpringDashpot;
    type Context = MeanPair;

    fn validate(&self, table: &str) -> Result<(), ContactError> {
        if let Some(k) = self.stiffness {
            positive(table, "stiffness", k)?;
        }
        if let Some(t) = self.contact_time {
            positive(table, "contact_time", t)?;
            check(
                self.stiffness.is_none(),
                table,
                "stiffness",
                self.stiffness.unwrap_or_default(),
                "not with contact_time (which sets the stiffness)",
            )?;
            check(
                self.damping.is_none() && self.damping_per_mass.is_none(),
                table,
                "contact_time",
                t,
                "with restitution only (contact_time and restitution set k and γ together)",
            )?;
        }
        let dashpots = [self.restitution, self.damping, self.damping_per_mass];
        check(
            dashpots.iter().filter(|d| d.is_some()).count() <= 1,
            table,
            "restitution",
            format!("{dashpots:?} (restitution, damping, damping_per_mass)"),
            "at most one of restitution, damping and damping_per_mass",
        )?;
        if let Some(e) = self.restitution {
            check(
                e.is_finite() && e > 0.0 && e <= 1.0,
                table,
                "restitution",
                e,
                "0 < e <= 1",
            )?;
        }
        for (field, d) in [
            ("damping", self.damping),
            ("damping_per_mass", self.damping_per_mass),
        ] {
            if let Some(d) = d {
                check(d.is_finite() && d >= 0.0, table, field, d, ">= 0, finite")?;
            }
        }
        Ok(())
    }

    fn build(&self, pair: &MeanPair) -> LinearSpringDashpot {
        let k = self.stiffness.unwrap_or(DEFAULT_STIFFNESS);
        if let Some(t_c) = self.contact_time {
            let e = self.restitution.unwrap_or(DEFAULT_RESTITUTION);
            return LinearSpringDashpot::from_contact_time(t_c, e, pair.m_red);
        }
        match (self.damping, self.damping_per_mass, self.restitution) {
            (Some(gamma), _, _) => LinearSpringDashpot {
                k,
                gamma,
                gamma_per_mass: 0.0,
            },
            (_, Some(gamma_per_mass), _) => LinearSpringDashpot {
                k,
                gamma: 0.0,
                gamma_per_mass,
            },
            (_, _, e) => LinearSpringDashpot::with_restitution(
                k,
                e.unwrap_or(DEFAULT_RESTITUTION),
                pair.m_red,
            ),
        }
    }
}
