//! `grainlaw collide`: a two-sphere collision through the engine, beside the closed-form
//! values from `shared/reference/contact_laws.md` where they exist.

use grainlaw_rve::collision::{collide, CollisionMeasurement, CollisionSpec};
use grainlaw_rve::contact::{Composite, CoulombSpring, Hertz, LinearSpringDashpot};
use grainlaw_rve::EngineError;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum NormalKind {
    Linear,
    Hertz,
}

/// Everything `grainlaw collide` takes (the CLI flags, one to one).
#[derive(Clone, Debug, clap::Args)]
pub struct CollideArgs {
    /// Normal contact law.
    #[arg(long, value_enum, default_value = "linear")]
    pub normal: NormalKind,
    /// Linear: contact duration t_c [s] (with --restitution).
    #[arg(long)]
    pub contact_time: Option<f64>,
    /// Normal restitution coefficient e_n in (0, 1] (linear with --contact-time; Hertz).
    #[arg(long)]
    pub restitution: Option<f64>,
    /// Linear: normal stiffness k [N/m] (with --damping).
    #[arg(long)]
    pub stiffness: Option<f64>,
    /// Linear: normal dashpot γ [kg/s].
    #[arg(long)]
    pub damping: Option<f64>,
    /// Hertz: Young's modulus E [Pa].
    #[arg(long)]
    pub youngs: Option<f64>,
    /// Hertz: Poisson ratio ν in [0, 0.5).
    #[arg(long, default_value_t = 0.0)]
    pub poisson: f64,
    /// Sphere radius [m] (both spheres).
    #[arg(long, default_value_t = 0.5)]
    pub radius: f64,
    /// Sphere density [kg/m³].
    #[arg(long, default_value_t = 1.909859)]
    pub density: f64,
    /// Relative normal approach speed [m/s].
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Initial relative tangential speed of the contact points [m/s].
    #[arg(long, default_value_t = 0.0)]
    pub tangential_speed: f64,
    /// Static friction coefficient μ_s (enables the tangential spring).
    #[arg(long)]
    pub friction: Option<f64>,
    /// Dynamic friction coefficient μ_d ≤ μ_s (default μ_s).
    #[arg(long)]
    pub dynamic_friction: Option<f64>,
    /// Tangential to normal stiffness ratio k_t/k_n (Hertz: k_n is the secant stiffness
    /// 4/3 E* sqrt(R* δ_max) of the elastic impact).
    #[arg(long, default_value_t = 2.0 / 7.0)]
    pub tangential_stiffness_ratio: f64,
    /// Steps per contact duration: dt = t_c / N.
    #[arg(long, default_value_t = 50.0)]
    pub dt_fraction: f64,
    /// Where inside a step the spheres touch, in [0, 1).
    #[arg(long, default_value_t = 0.3)]
    pub onset_phase: f64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Closed-form values (`None` where no closed form exists).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Analytic {
    pub contact_duration: Option<f64>,
    pub restitution: Option<f64>,
    pub max_overlap: Option<f64>,
    pub tangential_restitution: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CollideReport {
    pub measured: CollisionMeasurement,
    pub analytic: Analytic,
}

fn positive(field: &str, v: Option<f64>) -> Result<f64, EngineError> {
    match v {
        Some(v) if v > 0.0 && v.is_finite() => Ok(v),
        Some(v) => Err(EngineError::invalid(field, v, "> 0")),
        None => Err(EngineError::invalid(
            field,
            f64::NAN,
            "required for this law",
        )),
    }
}

fn restitution(v: Option<f64>) -> Result<f64, EngineError> {
    let e = v.unwrap_or(1.0);
    if e > 0.0 && e <= 1.0 {
        Ok(e)
    } else {
        Err(EngineError::invalid("restitution", e, "(0, 1]"))
    }
}

impl CollideArgs {
    fn pair_mass(&self) -> f64 {
        // Two identical spheres: m_red = m / 2.
        0.5 * self.density * 4.0 / 3.0 * std::f64::consts::PI * self.radius.powi(3)
    }

    fn linear(&self) -> Result<LinearSpringDashpot, EngineError> {
        match (self.contact_time, self.stiffness) {
            (Some(_), Some(_)) => Err(EngineError::invalid(
                "stiffness",
                self.stiffness.unwrap_or(f64::NAN),
                "either --contact-time/--restitution or --stiffness/--damping, not both",
            )),
            (Some(_), None) => Ok(LinearSpringDashpot::from_contact_time(
                positive("contact-time", self.contact_time)?,
                restitution(self.restitution)?,
                self.pair_mass(),
            )),
            (None, _) => {
                let damping = self.damping.unwrap_or(0.0);
                if !(damping >= 0.0 && damping.is_finite()) {
                    return Err(EngineError::invalid("damping", damping, ">= 0"));
                }
                Ok(LinearSpringDashpot {
                    k: positive("stiffness", self.stiffness)?,
                    gamma: damping,
                    gamma_per_mass: 0.0,
                })
            }
        }
    }

    fn hertz(&self) -> Result<Hertz, EngineError> {
        if !(0.0..0.5).contains(&self.poisson) {
            return Err(EngineError::invalid("poisson", self.poisson, "[0, 0.5)"));
        }
        Ok(Hertz::new(
            positive("youngs", self.youngs)?,
            self.poisson,
            restitution(self.restitution)?,
        ))
    }

    fn tangential(&self, k_n: f64) -> Result<Option<CoulombSpring>, EngineError> {
        let Some(mu_s) = self.friction else {
            return Ok(None);
        };
        if !(mu_s >= 0.0 && mu_s.is_finite()) {
            return Err(EngineError::invalid("friction", mu_s, ">= 0"));
        }
        let mu_d = self.dynamic_friction.unwrap_or(mu_s);
        if !(mu_d >= 0.0 && mu_d <= mu_s) {
            return Err(EngineError::invalid(
                "dynamic-friction",
                mu_d,
                &format!("[0, μ_s = {mu_s}]"),
            ));
        }
        let ratio = self.tangential_stiffness_ratio;
        if !(ratio > 0.0 && ratio.is_finite()) {
            return Err(EngineError::invalid(
                "tangential-stiffness-ratio",
                ratio,
                "> 0",
            ));
        }
        Ok(Some(CoulombSpring {
            k: ratio * k_n,
            gamma: 0.0,
            gamma_per_mass: 0.0,
            mu_static: mu_s,
            mu_dynamic: mu_d,
        }))
    }

    fn spec(&self) -> CollisionSpec {
        CollisionSpec {
            radius: self.radius,
            density: self.density,
            normal_speed: self.speed,
            tangential_speed: self.tangential_speed,
            dt_fraction: self.dt_fraction,
            onset_phase: self.onset_phase,
        }
    }
}

/// Run the collision the arguments describe.
pub fn run(args: &CollideArgs) -> Result<CollideReport, EngineError> {
    let spec = args.spec();
    let m_red = args.pair_mass();
    match args.normal {
        NormalKind::Linear => {
            let law = args.linear()?;
            let (t_c, e, dmax) = law.analytic(m_red, args.speed).ok_or_else(|| {
                EngineError::invalid(
                    "damping",
                    law.gamma,
                    "below critical damping 2 sqrt(k m_red)",
                )
            })?;
            let mut analytic = Analytic {
                contact_duration: Some(t_c),
                restitution: Some(e),
                max_overlap: Some(dmax),
                tangential_restitution: None,
            };
            let measured = match args.tangential(law.k)? {
                None => collide(Composite::normal_only(law), &spec)?,
                Some(t) => {
                    analytic.tangential_restitution =
                        linear_beta(&law, &t, m_red, args.speed, args.tangential_speed);
                    collide(Composite::with_friction(law, t), &spec)?
                }
            };
            Ok(CollideReport { measured, analytic })
        }
        NormalKind::Hertz => {
            let law = args.hertz()?;
            let elastic = args.restitution.unwrap_or(1.0) == 1.0;
            let (t_c, dmax) = law.analytic(m_red, 0.5 * args.radius, args.speed);
            let analytic = Analytic {
                contact_duration: elastic.then_some(t_c),
                // Damped Hertz: the target; the law reaches it only to about 1e-2.
                restitution: Some(args.restitution.unwrap_or(1.0)),
                max_overlap: elastic.then_some(dmax),
                tangential_restitution: None,
            };
            // A Hertz tangential stiffness is taken relative to k(δ_max) of the elastic
            // impact, the secant stiffness 4/3 E* sqrt(R* δ_max).
            let k_ref = 4.0 / 3.0 * law.e_star * (0.5 * args.radius * dmax).sqrt();
            let measured = match args.tangential(k_ref)? {
                None => collide(Composite::normal_only(law), &spec)?,
                Some(t) => collide(Composite::with_friction(law, t), &spec)?,
            };
            Ok(CollideReport { measured, analytic })
        }
    }
}

/// Tangential restitution of the linear law where a closed form exists:
/// - sticking throughout (checked on the analytic normal force): `β = −cos(ω_t t_c)`,
///   `ω_t = sqrt(k_t / m_t)`, `m_t = (2/7) m_red` (solid spheres); for an elastic normal
///   law this is the reference `β = −cos(π sqrt(7 k_t / (2 k_n)))`;
/// - gross sliding throughout, elastic normal law: `β = −1 + 7 μ_d v_n / v_t`
///   (impulse `μ_d · 2 m_red v_n`, contact-point mobility `3.5 / m_red`).
fn linear_beta(
    law: &LinearSpringDashpot,
    t: &CoulombSpring,
    m_red: f64,
    v_n: f64,
    v_t: f64,
) -> Option<f64> {
    if v_t <= 0.0 || t.gamma != 0.0 || t.gamma_per_mass != 0.0 {
        return None;
    }
    let (_, eta, w) = law.oscillator(m_red)?;
    let t_c = std::f64::consts::PI / w;
    let gamma = law.damping(m_red);
    let wt = (t.k / (2.0 / 7.0 * m_red)).sqrt();
    // Sticking: |k_t ξ(t)| ≤ μ_s f_n(t) over the whole contact, with
    // ξ = (v_t/ω_t) sin(ω_t t) and the damped normal solution δ = (v_n/ω) e^{−ηt} sin(ωt).
    let sticks = (1..2000).all(|k| {
        let s = t_c * k as f64 / 2000.0;
        let delta = v_n / w * (-eta * s).exp() * (w * s).sin();
        let rate = v_n / w * (-eta * s).exp() * (w * (w * s).cos() - eta * (w * s).sin());
        let fnorm = (law.k * delta + gamma * rate).max(0.0);
        (t.k * v_t / wt * (wt * s).sin()).abs() <= t.mu_static * fnorm
    });
    if sticks {
        return Some(-(wt * t_c).cos());
    }
    if gamma == 0.0 {
        let v_t_end = v_t - 7.0 * t.mu_dynamic * v_n;
        // Sliding from the first instant and never re-sticking: the spring's test force
        // grows faster than the friction limit, k_t v_t(t) ≥ μ_s k_n v_n at every t.
        if v_t_end > 0.0 && t.k * v_t_end >= t.mu_static * law.k * v_n {
            return Some(-1.0 + 7.0 * t.mu_dynamic * v_n / v_t);
        }
    }
    None
}

/// The readable table.
pub fn table(report: &CollideReport) -> String {
    let cell = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.9e}"));
    let row = |name: &str, m: Option<f64>, a: Option<f64>| {
        let rel = match (m, a) {
            (Some(m), Some(a)) => format!("{:.2e}", ((m - a) / a).abs()),
            _ => "—".into(),
        };
        format!("{name:<24} {:>18} {:>18} {rel:>10}\n", cell(m), cell(a))
    };
    let (m, a) = (&report.measured, &report.analytic);
    let mut s = format!(
        "{:<24} {:>18} {:>18} {:>10}\n",
        "quantity", "measured", "analytic", "rel. err"
    );
    s += &row(
        "contact_duration [s]",
        Some(m.contact_duration),
        a.contact_duration,
    );
    s += &row("restitution", Some(m.restitution), a.restitution);
    s += &row("max_overlap [m]", Some(m.max_overlap), a.max_overlap);
    if m.tangential_restitution.is_some() {
        s += &row(
            "tangential_restitution",
            m.tangential_restitution,
            a.tangential_restitution,
        );
    }
    s += &format!(
        "dt = {:.6e} s, {} steps in contact\n",
        m.dt, m.steps_in_contact
    );
    s
}
