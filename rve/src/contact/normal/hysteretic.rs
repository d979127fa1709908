//! Luding's hysteretic elasto-plastic adhesive normal law (Walton & Braun 1986; Luding,
//! "Cohesive, frictional powders: contact models for tension", Granular Matter 10,
//! 2008; MercuryDPM's `LinearPlasticViscoelasticNormalSpecies`).
//!
//! ```text
//! f_hys = k1 δ            virgin loading        (k2 (δ − δ0) ≥ k1 δ)
//!       = k2 (δ − δ0)     un- and reloading     (k1 δ > k2 (δ − δ0) > −kc δ)
//!       = −kc δ           adhesive branch       (k2 (δ − δ0) ≤ −kc δ)
//! f_n   = f_hys + γ δ̇,    δ0 = (1 − k1/k2) δ_max
//! k2(δ_max) = k1 + (k̂2 − k1) δ_max/δ*  below δ* = k̂2/(k̂2 − k1) φ_f a12, k̂2 above
//! ```
//! δ_max (history) grows on virgin loading up to δ*, beyond which the law is elastic on
//! the k̂2 branch (no more plastic work, as in MercuryDPM and YADE); on the adhesive
//! branch it is reset so that a reloading k2 line starts there,
//! δ_max = (k2 + kc)/(k2 − k1) δ. Without `plastic_flow_depth` φ_f, k2 = k̂2 throughout.
//! The Coulomb limit of friction uses the adhesion-augmented load f_n + kc δ (+ f_a).
//!
//! Optionally a reversible long-range attraction (the lecture's "long range force"):
//! −f_a added in contact and −f_a (1 + δ/s_c) over the gap 0 < −δ < s_c, continuous at
//! touching and conservative (potential −f_a (s_c + δ)²/(2 s_c) over the gap); the
//! contact then lasts while the gap is below s_c, which the neighbour search covers.
//!
//! Scene table `[contact.normal] model = "hysteretic"`: `loading_stiffness` k1
//! (default 5e4), `unloading_stiffness` k̂2 (default 1e5, > k1), `adhesion_stiffness` kc
//! (default 0), `plastic_flow_depth` φ_f (optional, > 0), a dashpot `damping` γ or
//! `damping_per_mass` γ/m_red (default none), `attraction_force` f_a (default 0) and
//! `attraction_range` s_c.

use super::super::error::{check, positive, ContactError};
use super::super::spec::{ClosedForm, Dashpot, LawSpec, MeanPair, Scale};
use super::super::{ContactState, Dissipation, Part};
use super::{NormalForce, NormalLaw};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hysteretic {
    /// k1, virgin loading.
    pub k1: f64,
    /// k̂2, un-/reloading (its largest value when it grows with δ_max).
    pub k2: f64,
    /// kc, the adhesive branch.
    pub kc: f64,
    /// φ_f, the plastic-flow depth as a fraction of a12 (`None`: constant k2).
    pub phi_f: Option<f64>,
    pub dashpot: Dashpot,
    /// f_a, the reversible long-range attraction at touching (0: none) …
    pub attraction: f64,
    /// … which falls linearly to zero at the gap s_c beyond touching.
    pub attraction_range: f64,
}

/// The history of a hysteretic contact: the largest overlap reached (reset on the
/// adhesive branch), which sets the plastic overlap δ0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlasticHistory {
    pub max_overlap: f64,
}

impl Hysteretic {
    /// δ* of a pair of effective radius R* (the plastic-flow limit; infinite for a
    /// constant k2). The length φ_f multiplies is the pair's effective diameter 2R*, a
    /// constant of the pair (MercuryDPM's choice; Luding's a12 = 2 a_i a_j/(a_i + a_j)
    /// differs from it by O(δ/r)).
    fn flow_limit(&self, r_eff: f64) -> f64 {
        match self.phi_f {
            Some(phi_f) => self.k2 / (self.k2 - self.k1) * phi_f * 2.0 * r_eff,
            None => f64::INFINITY,
        }
    }

    /// k2(δ_max): k̂2 for a constant k2 (`phi_f` absent) and beyond δ*.
    fn unloading_stiffness(&self, max_overlap: f64, flow_limit: f64) -> f64 {
        if self.phi_f.is_none() || max_overlap >= flow_limit {
            self.k2
        } else {
            self.k1 + (self.k2 - self.k1) * max_overlap / flow_limit
        }
    }

    /// s_c when the law attracts beyond touching, else 0.
    #[inline(always)]
    fn reach_of(&self) -> f64 {
        if self.attraction > 0.0 {
            self.attraction_range
        } else {
            0.0
        }
    }

    /// The potential of the attraction (f = dU/dδ for the repulsive-positive normal
    /// force), zero beyond s_c: −f_a (s_c + δ)²/(2 s_c) over the gap, −f_a (s_c/2 + δ)
    /// in contact.
    fn attraction_energy(&self, d: f64) -> f64 {
        let (fa, sc) = (self.attraction, self.attraction_range);
        if fa == 0.0 || d <= -sc {
            0.0
        } else if d < 0.0 {
            -fa * (sc + d) * (sc + d) / (2.0 * sc)
        } else {
            -fa * (0.5 * sc + d)
        }
    }

    /// The hysteretic force f_hys (no dashpot), moving the history along the branches.
    #[inline(always)]
    pub fn elastic_force(&self, s: &ContactState, h: &mut PlasticHistory) -> f64 {
        let d = s.overlap;
        let limit = self.flow_limit(s.r_eff);
        if d > h.max_overlap && h.max_overlap < limit {
            h.max_overlap = d.min(limit);
        }
        let k2 = self.unloading_stiffness(h.max_overlap, limit);
        let d0 = (1.0 - self.k1 / k2) * h.max_overlap;
        let f = k2 * (d - d0);
        if f <= -self.kc * d {
            h.max_overlap = self.reloading_from(d, limit);
            -self.kc * d
        } else {
            f
        }
    }

    /// The δ_max whose k2 line passes through the point (δ, −kc δ) of the adhesive
    /// branch, so that reloading starts there: k2 (δ − δ0) = −kc δ with
    /// δ0 = (1 − k1/k2) δ_max. For a constant k2, δ_max = (k2 + kc)/(k2 − k1) δ; with
    /// k2(δ_max) = k1 + a δ_max below δ* (a = (k̂2 − k1)/δ*) the condition is
    /// a δ_max² − a δ δ_max − (k1 + kc) δ = 0, whose positive root keeps the force
    /// and the stored energy continuous as δ_max moves (using the k2 of the old δ_max
    /// instead left the point off the new line).
    fn reloading_from(&self, d: f64, limit: f64) -> f64 {
        let constant = (self.k2 + self.kc) / (self.k2 - self.k1) * d;
        if self.phi_f.is_none() || constant >= limit {
            return constant;
        }
        let a = (self.k2 - self.k1) / limit;
        let c = (self.k1 + self.kc) * d;
        // The root (aδ + sqrt(a²δ² + 4ac))/(2a), written without the cancellation.
        2.0 * c / ((a * a * d * d + 4.0 * a * c).sqrt() - a * d)
    }

    /// The contact's force from f_hys = `hys` at the end of a step that moved the
    /// history from `before` to `h`: the attraction and the dashpot added, the plastic
    /// work and the dashpot's dissipation accounted, the Coulomb load augmented by the
    /// adhesion (kc δ + f_a).
    #[inline(always)]
    pub fn normal_force(
        &self,
        s: &ContactState,
        before: &PlasticHistory,
        h: &PlasticHistory,
        hys: f64,
        dt: f64,
        d: &mut Dissipation,
    ) -> NormalForce {
        if h != before && dt > 0.0 {
            d.plastic += self.plastic_work(s, before, h, hys);
        }
        let f = hys - self.attraction;
        let gamma = self.dashpot.of(s.m_red);
        let dashpot = gamma * s.overlap_rate;
        let total = f + dashpot;
        d.viscous += gamma * s.overlap_rate_half * s.overlap_rate_half * dt;
        NormalForce {
            force: total,
            friction_load: (total + self.kc * s.overlap + self.attraction).max(0.0),
        }
    }

    /// The plastic overlap δ0 = (1 − k1/k2) δ_max of a contact with history `h`.
    pub fn plastic_overlap(&self, s: &ContactState, h: &PlasticHistory) -> f64 {
        let k2 = self.unloading_stiffness(h.max_overlap, self.flow_limit(s.r_eff));
        (1.0 - self.k1 / k2) * h.max_overlap
    }

    /// The energy f_hys stores at overlap `d` with history `h`: what unloading along the
    /// current k2 line to zero force returns, ½ k2 (δ − δ0)². On the adhesive branch the
    /// line through the current point is the reloading line, so the energy is continuous
    /// there and goes to zero as the contact opens (δ0 → 0 with δ on that branch).
    fn stored(&self, d: f64, r_eff: f64, h: &PlasticHistory) -> f64 {
        if d <= 0.0 {
            return 0.0;
        }
        let k2 = self.unloading_stiffness(h.max_overlap, self.flow_limit(r_eff));
        let d0 = (1.0 - self.k1 / k2) * h.max_overlap;
        0.5 * k2 * (d - d0) * (d - d0)
    }

    /// The plastic work of a step that moved the history from `before` to `after`, at
    /// the end of which f_hys = `f`: the work of f_hys over the step (trapezoid in δ,
    /// as the leapfrog integrates it, from the overlap at the step before) less the
    /// change of the energy it stores. On virgin loading with a constant k2 it is
    /// (1 − k1/k2) ½ k1 (δ_b² − δ_a²), the triangle between the k1 and k2 lines.
    pub fn plastic_work(
        &self,
        s: &ContactState,
        before: &PlasticHistory,
        after: &PlasticHistory,
        f: f64,
    ) -> f64 {
        let prev = s.overlap_prev();
        let mut at_prev = *s;
        at_prev.overlap = prev;
        let f_prev = if prev > 0.0 {
            self.elastic_force(&at_prev, &mut before.clone())
        } else {
            0.0
        };
        0.5 * (f_prev + f) * (s.overlap - prev)
            - (self.stored(s.overlap, s.r_eff, after) - self.stored(prev, s.r_eff, before))
    }
}

impl Part for Hysteretic {
    type History = PlasticHistory;

    /// The energy recoverable by unloading along the current k2 line to zero force,
    /// ½ k2 (δ − δ0)², plus the potential of the long-range attraction. The work of
    /// pulling a pair apart along the adhesive branch is plastic work: reloading from
    /// there follows a new k2 line, it does not give the work back.
    fn energy(&self, s: &ContactState, h: &PlasticHistory) -> f64 {
        self.attraction_energy(s.overlap) + self.stored(s.overlap, s.r_eff, h)
    }

    fn jumps_at_touch(&self) -> bool {
        self.dashpot != Dashpot::default()
    }
}

impl NormalLaw for Hysteretic {
    #[inline(always)]
    fn force(
        &self,
        s: &ContactState,
        h: &mut PlasticHistory,
        dt: f64,
        d: &mut Dissipation,
    ) -> NormalForce {
        let before = *h;
        let hys = self.elastic_force(s, h);
        self.normal_force(s, &before, h, hys, dt, d)
    }

    /// The long-range tail −f_a (1 + δ/s_c) over the gap −δ < s_c.
    #[inline(always)]
    fn gap_force(&self, s: &ContactState, _h: &mut PlasticHistory) -> f64 {
        -self.attraction * (1.0 + s.overlap / self.attraction_range).max(0.0)
    }

    #[inline(always)]
    fn reach(&self, _radius_i: f64, _radius_j: f64, _h: &PlasticHistory) -> f64 {
        self.reach_of()
    }

    fn max_reach(&self, _max_radius: f64) -> f64 {
        self.reach_of()
    }

    /// The elastic half period on the stiffest branch, π sqrt(m/k̂2): the time step
    /// must resolve unloading.
    fn contact_time(&self, m_red: f64, _r_eff: f64, _speed: f64) -> f64 {
        std::f64::consts::PI * (m_red / self.k2).sqrt()
    }

    fn scale(&self, _pair: &MeanPair) -> Scale {
        Scale {
            stiffness: self.k2,
            dashpot: self.dashpot,
        }
    }

    /// A collision at speed v without a dashpot, by the energy balance of the lecture
    /// (Luding 2008): loading on k1 to δ_max = v sqrt(m/k1) (beyond δ*, on to δ* and
    /// elastically on the k̂2 branch), unloading on k2(δ_max) to δ0 = (1 − k1/k2) δ_max
    /// returns ½ k2 (δ_max − δ0)², and the adhesive branch takes back the triangle
    /// ½ kc δ_min δ0 with δ_min = (k2 − k1)/(k2 + kc) δ_max:
    /// e² = [k2 (δ_max − δ0)² − kc δ_min δ0] / (m v²); without adhesion and with a
    /// constant k2, e = sqrt(k1/k2). The pair sticks (e = 0) where e² ≤ 0. The duration
    /// has a closed form only without adhesion and with a constant k2:
    /// π/2 [sqrt(m/k1) + sqrt(m/k2)] + δ0/(e v) (the overlap closes in free flight).
    fn closed_form(&self, m_red: f64, r_eff: f64, speed: f64) -> ClosedForm {
        if self.dashpot != Dashpot::default() || self.attraction != 0.0 {
            return ClosedForm::default();
        }
        let limit = self.flow_limit(r_eff);
        let first = speed * (m_red / self.k1).sqrt();
        // (largest overlap, its history value δ_max, k2 and δ0)
        let (dmax, history, k2, d0) = if first <= limit {
            let k2 = self.unloading_stiffness(first, limit);
            (first, first, k2, (1.0 - self.k1 / k2) * first)
        } else {
            let d0 = (1.0 - self.k1 / self.k2) * limit;
            let rest = (m_red * speed * speed - self.k1 * limit * limit) / self.k2;
            let dmax = d0 + ((limit - d0).powi(2) + rest).sqrt();
            (dmax, limit, self.k2, d0)
        };
        let dmin = (k2 - self.k1) / (k2 + self.kc) * history;
        let e2 = (k2 * (dmax - d0).powi(2) - self.kc * dmin * d0) / (m_red * speed * speed);
        let e = e2.max(0.0).sqrt();
        let half = std::f64::consts::FRAC_PI_2;
        let duration = (self.kc == 0.0 && self.phi_f.is_none()).then(|| {
            half * ((m_red / self.k1).sqrt() + (m_red / self.k2).sqrt()) + d0 / (e * speed)
        });
        ClosedForm {
            contact_duration: duration,
            restitution: Some(e),
            max_overlap: Some(dmax),
            zero_force_overlap: Some(d0),
            tangential_restitution: None,
        }
    }
}

/// `[contact.normal] model = "hysteretic"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HystereticSpec {
    pub loading_stiffness: f64,
    pub unloading_stiffness: f64,
    pub adhesion_stiffness: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plastic_flow_depth: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_per_mass: Option<f64>,
    /// f_a: a reversible attraction beyond touching (0: none) …
    pub attraction_force: f64,
    /// … reaching this gap s_c.
    pub attraction_range: f64,
}

impl Default for HystereticSpec {
    fn default() -> Self {
        HystereticSpec {
            loading_stiffness: 5e4,
            unloading_stiffness: 1e5,
            adhesion_stiffness: 0.0,
            plastic_flow_depth: None,
            damping: None,
            damping_per_mass: None,
            attraction_force: 0.0,
            attraction_range: 0.0,
        }
    }
}

impl LawSpec for HystereticSpec {
    type Law = Hysteretic;
    type Context = MeanPair;

    fn validate(&self, table: &str) -> Result<(), ContactError> {
        positive(table, "loading_stiffness", self.loading_stiffness)?;
        check(
            self.unloading_stiffness.is_finite()
                && self.unloading_stiffness > self.loading_stiffness,
            table,
            "unloading_stiffness",
            self.unloading_stiffness,
            &format!("> loading_stiffness = {} (k̂2 > k1)", self.loading_stiffness),
        )?;
        check(
            self.adhesion_stiffness.is_finite() && self.adhesion_stiffness >= 0.0,
            table,
            "adhesion_stiffness",
            self.adhesion_stiffness,
            ">= 0, finite",
        )?;
        if let Some(phi) = self.plastic_flow_depth {
            positive(table, "plastic_flow_depth", phi)?;
        }
        check(
            self.damping.is_none() || self.damping_per_mass.is_none(),
            table,
            "damping",
            self.damping.unwrap_or_default(),
            "one of damping and damping_per_mass",
        )?;
        check(
            self.attraction_force.is_finite() && self.attraction_force >= 0.0,
            table,
            "attraction_force",
            self.attraction_force,
            ">= 0, finite",
        )?;
        if self.attraction_force > 0.0 {
            positive(table, "attraction_range", self.attraction_range)?;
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

    fn build(&self, _pair: &MeanPair) -> Hysteretic {
        Hysteretic {
            k1: self.loading_stiffness,
            k2: self.unloading_stiffness,
            kc: self.adhesion_stiffness,
            phi_f: self.plastic_flow_depth,
            dashpot: Dashpot {
                gamma: self.damping.unwrap_or(0.0),
                gamma_per_mass: self.damping_per_mass.unwrap_or(0.0),
            },
            attraction: self.attraction_force,
            attraction_range: self.attraction_range,
        }
    }
}
