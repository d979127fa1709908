//! Sintering: Luding's hysteretic adhesive law whose plastic overlap also grows with
//! time under load (Luding, Manetsberger & Müllers, "A discrete model for long-time
//! sintering", J. Mech. Phys. Solids 53, 2005; MercuryDPM's `SinterNormalSpecies`,
//! whose constant-rate type has dδ0/dt ∝ f_n).
//!
//! ```text
//! f_hys as in the hysteretic law, with δ0 = (1 − k1/k2) δ_max (constant k2)
//! dδ0/dt = max(f_hys, 0) / η(T),   η(T) = η_ref exp[T_a (1/T − 1/T_ref)]
//! ```
//! a viscous neck growth: under a constant load f the plastic overlap grows as
//! δ0(t) = δ0(0) + f t / η(T), faster where the temperature is higher (an Arrhenius
//! viscosity with activation temperature T_a = Q/R). The temperature is a coefficient a
//! stage sets (`[stage.contact.normal] temperature = ...`), so a scene runs the
//! lecture's sequence: preparation, heating, sintering under pressure, cooling,
//! relaxation, test. A grown δ0 is kept as δ_max = δ0/(1 − k1/k2), so reloading follows
//! the k2 line of the sintered contact.
//!
//! Scene table `[contact.normal] model = "sinter"`: the hysteretic law's
//! `loading_stiffness` k1 (5e4), `unloading_stiffness` k2 (1e5), `adhesion_stiffness` kc
//! (0), `damping` or `damping_per_mass`; `viscosity` η_ref (1e3, force·time/length),
//! `activation_temperature` T_a (0: no temperature dependence), `reference_temperature`
//! T_ref (1), `temperature` T (T_ref), all temperatures in the scene's unit (K in SI).

use super::super::error::{check, positive, ContactError};
use super::super::spec::{ClosedForm, LawSpec, MeanPair, Scale};
use super::super::{ContactState, Dissipation, Part};
use super::hysteretic::{Hysteretic, HystereticSpec, PlasticHistory};
use super::{NormalForce, NormalLaw};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sinter {
    pub hysteretic: Hysteretic,
    /// η_ref.
    pub viscosity: f64,
    /// T_a = Q/R.
    pub activation_temperature: f64,
    pub reference_temperature: f64,
    /// T, set by the stages.
    pub temperature: f64,
}

impl Sinter {
    /// η(T) = η_ref exp[T_a (1/T − 1/T_ref)].
    pub fn viscosity_at(&self, temperature: f64) -> f64 {
        let t_a = self.activation_temperature;
        self.viscosity * (t_a * (1.0 / temperature - 1.0 / self.reference_temperature)).exp()
    }
}

impl Part for Sinter {
    type History = PlasticHistory;

    fn energy(&self, s: &ContactState, h: &PlasticHistory) -> f64 {
        self.hysteretic.energy(s, h)
    }

    fn jumps_at_touch(&self) -> bool {
        self.hysteretic.jumps_at_touch()
    }

    fn coefficients(&self) -> &'static [(&'static str, &'static str)] {
        &[(
            "temperature",
            "> 0, finite (in the unit of reference_temperature)",
        )]
    }

    fn set(&mut self, name: &str, value: f64) -> Result<(), ContactError> {
        positive("stage.contact.normal", name, value)?;
        self.temperature = value;
        Ok(())
    }
}

impl NormalLaw for Sinter {
    #[inline(always)]
    fn force(
        &self,
        s: &ContactState,
        h: &mut PlasticHistory,
        dt: f64,
        d: &mut Dissipation,
    ) -> NormalForce {
        let law = &self.hysteretic;
        let before = *h;
        let mut f = law.elastic_force(s, h);
        if f > 0.0 {
            // δ0 grows by f dt/η; with a constant k2, δ_max by that over (1 − k1/k2).
            // The force is that of the grown neck, so that force and stored energy
            // belong to one state (taken before the growth, they lag it by O(f dt/η)).
            let grown = f * dt / self.viscosity_at(self.temperature);
            h.max_overlap += grown / (1.0 - law.k1 / law.k2);
            f = law.elastic_force(s, h);
        }
        // The neck's growth releases the stored energy f Δδ0 = f² dt/η (viscous flow
        // of the neck), counted with the hysteresis as plastic work.
        law.normal_force(s, &before, h, f, dt, d)
    }

    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64 {
        self.hysteretic.contact_time(m_red, r_eff, speed)
    }

    fn scale(&self, pair: &MeanPair) -> Scale {
        self.hysteretic.scale(pair)
    }

    /// A collision is over in t_c, far shorter than any sintering time: the hysteretic
    /// law's closed forms hold to O(f t_c/η).
    fn closed_form(&self, m_red: f64, r_eff: f64, speed: f64) -> ClosedForm {
        self.hysteretic.closed_form(m_red, r_eff, speed)
    }
}

/// `[contact.normal] model = "sinter"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SinterSpec {
    pub loading_stiffness: f64,
    pub unloading_stiffness: f64,
    pub adhesion_stiffness: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_per_mass: Option<f64>,
    pub viscosity: f64,
    pub activation_temperature: f64,
    pub reference_temperature: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
}

impl Default for SinterSpec {
    fn default() -> Self {
        let h = HystereticSpec::default();
        SinterSpec {
            loading_stiffness: h.loading_stiffness,
            unloading_stiffness: h.unloading_stiffness,
            adhesion_stiffness: h.adhesion_stiffness,
            damping: None,
            damping_per_mass: None,
            viscosity: 1e3,
            activation_temperature: 0.0,
            reference_temperature: 1.0,
            temperature: None,
        }
    }
}

impl SinterSpec {
    fn hysteretic(&self) -> HystereticSpec {
        HystereticSpec {
            loading_stiffness: self.loading_stiffness,
            unloading_stiffness: self.unloading_stiffness,
            adhesion_stiffness: self.adhesion_stiffness,
            plastic_flow_depth: None,
            damping: self.damping,
            damping_per_mass: self.damping_per_mass,
            ..HystereticSpec::default()
        }
    }
}

impl LawSpec for SinterSpec {
    type Law = Sinter;
    type Context = MeanPair;

    fn validate(&self, table: &str) -> Result<(), ContactError> {
        self.hysteretic().validate(table)?;
        positive(table, "viscosity", self.viscosity)?;
        check(
            self.activation_temperature.is_finite() && self.activation_temperature >= 0.0,
            table,
            "activation_temperature",
            self.activation_temperature,
            ">= 0, finite (Q/R)",
        )?;
        positive(table, "reference_temperature", self.reference_temperature)?;
        if let Some(t) = self.temperature {
            positive(table, "temperature", t)?;
        }
        Ok(())
    }

    fn build(&self, pair: &MeanPair) -> Sinter {
        Sinter {
            hysteretic: self.hysteretic().build(pair),
            viscosity: self.viscosity,
            activation_temperature: self.activation_temperature,
            reference_temperature: self.reference_temperature,
            temperature: self.temperature.unwrap_or(self.reference_temperature),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn state(overlap: f64) -> ContactState {
        ContactState {
            n: Vector3::x(),
            overlap,
            overlap_rate: 0.0,
            overlap_rate_half: 0.0,
            vt: Vector3::zeros(),
            vt_half: Vector3::zeros(),
            n_half: Vector3::x(),
            overlap_half: overlap,
            w_rel: Vector3::zeros(),
            w_rel_half: Vector3::zeros(),
            radius_i: 0.5,
            radius_j: 0.5,
            m_red: 0.5,
            r_eff: 0.25,
            distance_prev_sq: f64::NAN,
        }
    }

    /// A pair held at a constant load f (the overlap follows δ0 + f/k2, on the unloading
    /// line) grows its plastic overlap as the rate law integrates in closed form,
    /// δ0(t) = δ0(0) + f t/η(T) — exactly, since the rate is constant under a constant
    /// load (1e-12 relative) — and faster at the higher temperature by
    /// η(T1)/η(T2) = exp[T_a (1/T1 − 1/T2)] (T_a = 6000, T = 1000 and 1200: 2.718).
    #[test]
    fn plastic_overlap_grows_at_the_rate_law_faster_when_hotter() {
        let spec = SinterSpec {
            viscosity: 1e4,
            activation_temperature: 6000.0,
            reference_temperature: 1000.0,
            ..SinterSpec::default()
        };
        let pair = MeanPair::of_spheres(0.5, 6.0 / std::f64::consts::PI);
        let load = 50.0;
        let (dt, steps) = (1e-4, 20_000);
        let grow = |temperature: f64| {
            let mut law = spec.build(&pair);
            law.set("temperature", temperature).unwrap();
            let k = law.hysteretic;
            // First loading to the load on k1, then held there.
            let mut h = PlasticHistory::default();
            let start = load / k.k1;
            law.force(&state(start), &mut h, 0.0, &mut Dissipation::default());
            let d0 = |h: &PlasticHistory| (1.0 - k.k1 / k.k2) * h.max_overlap;
            let before = d0(&h);
            let mut dissipated = Dissipation::default();
            let mut prev = start;
            for _ in 0..steps {
                let mut s = state(d0(&h) + load / k.k2);
                s.distance_prev_sq = (1.0 - prev).powi(2);
                prev = s.overlap;
                let f = law.force(&s, &mut h, dt, &mut dissipated).force;
                // The rate is taken at the load; the force is that of the grown neck.
                let lag = k.k2 * load * dt / law.viscosity_at(temperature);
                assert!(
                    (f - (load - lag)).abs() < 1e-9 * load,
                    "held at the load: {f}"
                );
            }
            let grown = d0(&h) - before;
            let expected = load * dt * steps as f64 / law.viscosity_at(temperature);
            assert!((grown - expected).abs() < 1e-12 * expected.max(1e-300) + 1e-15);
            // The neck's flow dissipates ∫ f dδ0 = f Δδ0, with the force of the grown
            // neck f − k2 dδ0 per step (2.7e-3 of f when hot), and on the first step,
            // from the virgin line at rest, ½ k2 dδ0² more: the check includes both.
            let step = load * dt / law.viscosity_at(temperature);
            let work = (load - k.k2 * step) * grown + 0.5 * k.k2 * step * step;
            assert!(
                (dissipated.plastic - work).abs() < 1e-9 * work,
                "{} vs {work}",
                dissipated.plastic
            );
            grown
        };
        let (cold, hot) = (grow(1000.0), grow(1200.0));
        let ratio = (6000.0f64 * (1.0 / 1000.0 - 1.0 / 1200.0)).exp();
        assert!((hot / cold - ratio).abs() < 1e-9 * ratio, "{hot} / {cold}");
        assert!(hot > cold);
    }
}
