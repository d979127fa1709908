//! Tangential spring-dashpot with static and dynamic Coulomb friction (Luding's
//! lecture; MercuryDPM's `SlidingFrictionSpecies`; LAMMPS' `gran/hooke/history`).
//!
//! Scene table `[contact.tangential] model = "coulomb"`: `friction` μ_s (default 0.5),
//! `dynamic_friction` μ_d ≤ μ_s (default μ_s), `stiffness_ratio` k_t/k_n (default 2/7,
//! equal normal and tangential frequencies), `damping_ratio` γ_t/γ_n (default 0).
//! A stage may change `friction` (μ_s and μ_d together) and `dynamic_friction`.

use super::super::error::{check, ContactError};
use super::super::spec::{LawSpec, PartContext};
use super::super::{ContactState, Dissipation, NormalForce, NormalLaw, Part};
use super::TangentialLaw;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Tangential spring-dashpot with static and dynamic Coulomb friction, with
/// `γ_t,eff = gamma + gamma_per_mass · m_red`.
///
/// The lecture's threshold is `μ_sd`: `μ_s` while the contact sticks, `μ_d` once it
/// slides, so that a sliding contact keeps sliding at exactly `μ_d f_n` until the test
/// force falls below `μ_d f_n`, and a sticking one holds until `μ_s f_n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoulombSpring {
    pub k: f64,
    pub gamma: f64,
    pub gamma_per_mass: f64,
    pub mu_static: f64,
    pub mu_dynamic: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SpringHistory {
    /// Tangential spring ξ (elongation), kept in the tangent plane.
    pub spring: Vector3<f64>,
    pub sliding: bool,
}

/// The valid range of a friction coefficient (a very large μ stands for perfect
/// sticking, as in the closed-form collision tests).
pub const FRICTION_RANGE: &str = ">= 0, finite";

impl Part for CoulombSpring {
    type History = SpringHistory;

    fn energy(&self, _s: &ContactState, h: &SpringHistory) -> f64 {
        0.5 * self.k * h.spring.norm_squared()
    }

    fn jumps_at_touch(&self) -> bool {
        self.gamma != 0.0 || self.gamma_per_mass != 0.0
    }

    fn coefficients(&self) -> &'static [(&'static str, &'static str)] {
        &[
            ("friction", ">= 0, finite (sets μ_s and μ_d)"),
            ("dynamic_friction", "0 ..= μ_s"),
        ]
    }

    fn set(&mut self, name: &str, value: f64) -> Result<(), ContactError> {
        let table = "stage.contact.tangential";
        check(
            value.is_finite() && value >= 0.0,
            table,
            name,
            value,
            FRICTION_RANGE,
        )?;
        match name {
            "friction" => {
                self.mu_static = value;
                self.mu_dynamic = value;
            }
            _ => {
                check(value <= self.mu_static, table, name, value, "<= μ_s")?;
                self.mu_dynamic = value;
            }
        }
        Ok(())
    }
}

impl TangentialLaw for CoulombSpring {
    #[inline(always)]
    fn force(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut SpringHistory,
        dt: f64,
        d: &mut Dissipation,
    ) -> Vector3<f64> {
        let gamma = self.gamma + self.gamma_per_mass * s.m_red;
        let limits = (self.mu_static, self.mu_dynamic);
        let step = limited_spring(
            h,
            &s.n,
            &s.vt_half,
            &s.vt,
            dt,
            self.k,
            gamma,
            limits,
            normal.friction_load,
        );
        d.viscous += step.viscous;
        d.sliding += step.slip;
        step.force
    }

    /// Tangential restitution with a linear normal law, where a closed form exists:
    /// - sticking throughout (checked on the analytic normal force): `β = −cos(ω_t t_c)`,
    ///   `ω_t = sqrt(k_t / m_t)`, `m_t = (2/7) m_red` (solid spheres); for an elastic
    ///   normal law this is the reference `β = −cos(π sqrt(7 k_t / (2 k_n)))`;
    /// - gross sliding throughout, elastic normal law: `β = −1 + 7 μ_d v_n / v_t`
    ///   (impulse `μ_d · 2 m_red v_n`, contact-point mobility `3.5 / m_red`).
    fn restitution_closed_form<N: NormalLaw>(
        &self,
        normal: &N,
        m_red: f64,
        v_n: f64,
        v_t: f64,
    ) -> Option<f64> {
        if v_t <= 0.0 || self.gamma != 0.0 || self.gamma_per_mass != 0.0 {
            return None;
        }
        let (k_n, gamma) = normal.linear_oscillator(m_red)?;
        let eta = gamma / (2.0 * m_red);
        let wsq = k_n / m_red - eta * eta;
        if wsq <= 0.0 {
            return None;
        }
        let w = wsq.sqrt();
        let t_c = std::f64::consts::PI / w;
        let wt = (self.k / (2.0 / 7.0 * m_red)).sqrt();
        // Sticking: |k_t ξ(t)| ≤ μ_s f_n(t) over the whole contact, with
        // ξ = (v_t/ω_t) sin(ω_t t) and the damped normal solution δ = (v_n/ω) e^{−ηt} sin(ωt).
        let sticks = (1..2000).all(|k| {
            let s = t_c * k as f64 / 2000.0;
            let delta = v_n / w * (-eta * s).exp() * (w * s).sin();
            let rate = v_n / w * (-eta * s).exp() * (w * (w * s).cos() - eta * (w * s).sin());
            let fnorm = (k_n * delta + gamma * rate).max(0.0);
            (self.k * v_t / wt * (wt * s).sin()).abs() <= self.mu_static * fnorm
        });
        if sticks {
            return Some(-(wt * t_c).cos());
        }
        if gamma == 0.0 {
            let v_t_end = v_t - 7.0 * self.mu_dynamic * v_n;
            // Sliding from the first instant and never re-sticking: the spring's test
            // force grows faster than the friction limit, k_t v_t(t) ≥ μ_s k_n v_n.
            if v_t_end > 0.0 && self.k * v_t_end >= self.mu_static * k_n * v_n {
                return Some(-1.0 + 7.0 * self.mu_dynamic * v_n / v_t);
            }
        }
        None
    }
}

/// `[contact.tangential] model = "coulomb"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CoulombSpec {
    /// μ_s.
    pub friction: f64,
    /// μ_d (default μ_s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dynamic_friction: Option<f64>,
    /// k_t / k_n (of the normal law's stiffness scale).
    pub stiffness_ratio: f64,
    /// γ_t / γ_n (of the normal law's dashpot at the mean pair).
    pub damping_ratio: f64,
}

impl Default for CoulombSpec {
    fn default() -> Self {
        CoulombSpec {
            friction: 0.5,
            dynamic_friction: None,
            stiffness_ratio: 2.0 / 7.0,
            damping_ratio: 0.0,
        }
    }
}

impl LawSpec for CoulombSpec {
    type Law = CoulombSpring;
    type Context = PartContext;

    fn validate(&self, table: &str) -> Result<(), ContactError> {
        let mu =
            |field: &str, v: f64| check(v.is_finite() && v >= 0.0, table, field, v, FRICTION_RANGE);
        mu("friction", self.friction)?;
        if let Some(d) = self.dynamic_friction {
            mu("dynamic_friction", d)?;
            check(
                d <= self.friction,
                table,
                "dynamic_friction",
                d,
                &format!("<= friction = {} (μ_d <= μ_s)", self.friction),
            )?;
        }
        check(
            self.stiffness_ratio.is_finite() && self.stiffness_ratio > 0.0,
            table,
            "stiffness_ratio",
            self.stiffness_ratio,
            "> 0 (2/7 for equal normal and tangential frequencies)",
        )?;
        check(
            self.damping_ratio.is_finite() && self.damping_ratio >= 0.0,
            table,
            "damping_ratio",
            self.damping_ratio,
            ">= 0",
        )
    }

    fn build(&self, ctx: &PartContext) -> CoulombSpring {
        let dashpot = ctx.normal.dashpot.scaled(self.damping_ratio);
        CoulombSpring {
            k: self.stiffness_ratio * ctx.normal.stiffness,
            gamma: dashpot.gamma,
            gamma_per_mass: dashpot.gamma_per_mass,
            mu_static: self.friction,
            mu_dynamic: self.dynamic_friction.unwrap_or(self.friction),
        }
    }
}

/// The result of one step of [`limited_spring`].
pub(crate) struct SpringStep {
    pub force: Vector3<f64>,
    /// Energy the dashpot dissipated, γ v·v dt.
    pub viscous: f64,
    /// Energy the Coulomb limit dissipated: the return of the trial spring ξ* to the
    /// limit, ½ k (ξ_a + ξ_b)·(ξ* − ξ_b) — the work of the spring force (trapezoid over
    /// the step) less the change of its energy; zero while it sticks.
    pub slip: f64,
}

/// One step of a spring-dashpot in the tangent plane with a static/dynamic Coulomb
/// limit (the lecture's algorithm), for sliding and rolling alike: `v_half` increments
/// the spring, `v` drives the dashpot, `load` is the normal load the limits multiply.
/// Returns the force and what it dissipated; `h` keeps the spring and whether it slides.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn limited_spring(
    h: &mut SpringHistory,
    n: &Vector3<f64>,
    v_half: &Vector3<f64>,
    v: &Vector3<f64>,
    dt: f64,
    k: f64,
    gamma: f64,
    (mu_static, mu_dynamic): (f64, f64),
    load: f64,
) -> SpringStep {
    // 1. Rotate the spring into the current tangent plane, keeping its length
    //    (objectivity: a rigid rotation of the pair does not stretch it).
    let xi = h.spring;
    let len2 = xi.norm_squared();
    let mut proj = xi - n * n.dot(&xi);
    let plen2 = proj.norm_squared();
    if plen2 > 0.0 {
        proj *= (len2 / plen2).sqrt();
    }
    // The increment over this step, with the half-step velocity that also moved the
    // positions, so the spring is the elongation at the end of the step; kept in the
    // current tangent plane (the half-step velocity is tangent to the half-step one).
    let v_half = v_half - n * n.dot(v_half);
    let xi = proj + v_half * dt;
    // 2. Test force.
    let f0 = -xi * k - v * gamma;
    let mu = if h.sliding { mu_dynamic } else { mu_static };
    let limit = mu * load;
    let f0n2 = f0.norm_squared();
    let viscous = gamma * v_half.norm_squared() * dt;
    if f0n2 <= limit * limit {
        // 3. Stick.
        h.spring = xi;
        h.sliding = false;
        SpringStep {
            force: f0,
            viscous,
            slip: 0.0,
        }
    } else {
        // 4. Slide at the dynamic limit; reset the spring to match it.
        let ft = f0 * (mu_dynamic * load / f0n2.sqrt());
        h.spring = -(ft + v * gamma) / k;
        h.sliding = true;
        SpringStep {
            force: ft,
            viscous,
            slip: 0.5 * k * (proj + h.spring).dot(&(xi - h.spring)),
        }
    }
}
