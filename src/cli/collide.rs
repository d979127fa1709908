//! `grainlaw collide`: a two-sphere collision through the engine, beside the closed-form
//! values of the law where they exist. The law is built by the same registry as a
//! scene's: from the flags (linear or Hertz, Coulomb friction), or from the
//! `[contact]` tables of a file (`--law FILE.toml`), so every law a scene can name
//! collides here too.

use crate::scene::{Dim, Units};
use grainlaw_rve::collision::{collide, CollisionMeasurement, CollisionSpec};
use grainlaw_rve::contact::{
    ClosedForm, ContactSpec, CoulombSpec, HertzSpec, LinearSpec, MeanPair, NormalSpec,
    TangentialSpec,
};
use grainlaw_rve::EngineError;
use serde::Serialize;
use std::path::PathBuf;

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
    /// Tangential to normal stiffness ratio k_t/k_n (Hertz: of the law's stiffness
    /// scale, the tangent 2 E* sqrt(R* δ) at δ = 1 % of the radius, as in scenes).
    #[arg(long, default_value_t = 2.0 / 7.0)]
    pub tangential_stiffness_ratio: f64,
    /// Steps per contact duration: dt = t_c / N.
    #[arg(long, default_value_t = 50.0)]
    pub dt_fraction: f64,
    /// Where inside a step the spheres touch, in [0, 1).
    #[arg(long, default_value_t = 0.3)]
    pub onset_phase: f64,
    /// The law from the `[contact]` tables of a TOML file (a scene, or a file with
    /// only `[contact.normal]`, `[contact.tangential]`, …); replaces the law flags.
    #[arg(long)]
    pub law: Option<PathBuf>,
    /// Draw the force–overlap loop of the collision (loading, unloading, adhesive
    /// branch) into this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CollideReport {
    pub measured: CollisionMeasurement,
    pub analytic: ClosedForm,
}

fn required(field: &str, v: Option<f64>) -> Result<f64, EngineError> {
    v.ok_or_else(|| EngineError::invalid(field, f64::NAN, "required for this law"))
}

impl CollideArgs {
    /// The `[contact]` the flags (or `--law`) describe.
    pub fn contact(&self) -> Result<ContactSpec, String> {
        if let Some(path) = &self.law {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("--law {}: {e}", path.display()))?;
            return law_file(&text).map_err(|e| format!("--law {}: {e}", path.display()));
        }
        let normal = match self.normal {
            NormalKind::Linear => {
                if self.contact_time.is_none() {
                    required("stiffness", self.stiffness).map_err(|e| e.to_string())?;
                }
                // A collision is elastic unless a dashpot is asked for.
                let dashpot_given = self.restitution.is_some() || self.damping.is_some();
                NormalSpec::Linear(LinearSpec {
                    stiffness: self.stiffness,
                    contact_time: self.contact_time,
                    restitution: match (self.contact_time, dashpot_given) {
                        (Some(_), _) => Some(self.restitution.unwrap_or(1.0)),
                        (None, _) => self.restitution,
                    },
                    damping: match (self.contact_time, dashpot_given) {
                        (None, false) => Some(0.0),
                        _ => self.damping,
                    },
                    damping_per_mass: None,
                })
            }
            NormalKind::Hertz => NormalSpec::Hertz(HertzSpec {
                youngs: required("youngs", self.youngs).map_err(|e| e.to_string())?,
                poisson: self.poisson,
                restitution: self.restitution.unwrap_or(1.0),
            }),
        };
        let tangential = match self.friction {
            None => TangentialSpec::None(Default::default()),
            Some(mu) => TangentialSpec::Coulomb(CoulombSpec {
                friction: mu,
                dynamic_friction: self.dynamic_friction,
                stiffness_ratio: self.tangential_stiffness_ratio,
                damping_ratio: 0.0,
            }),
        };
        Ok(ContactSpec {
            normal,
            tangential,
            ..ContactSpec::default()
        })
    }

    /// The unit system of the plot: the `units` of a `--law` file, else SI (the flags').
    fn units(&self) -> Result<Units, String> {
        let Some(path) = &self.law else {
            return Ok(Units::Si);
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("--law {}: {e}", path.display()))?;
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| format!("--law {}: {e}", path.display()))?;
        match table.get("units") {
            // Without `units` a law file is read in the flags' SI.
            None => Ok(Units::Si),
            Some(v) => {
                Units::from_value(Some(v)).map_err(|e| format!("--law {}: {e}", path.display()))
            }
        }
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

/// The `[contact]` of a law file, checked as a scene's.
fn law_file(text: &str) -> Result<ContactSpec, String> {
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
    let contact = table
        .get("contact")
        .ok_or("no [contact] table ([contact.normal] model = ..., and the other slots)")?;
    crate::scene::check_contact(contact)?;
    contact
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| e.to_string())
}

/// Run the collision the arguments describe.
pub fn run(args: &CollideArgs) -> Result<CollideReport, String> {
    let contact = args.contact()?;
    let pair = MeanPair::of_spheres(args.radius, args.density);
    let law = contact.build(&pair).map_err(|e| e.to_string())?;
    let measured = collide(&*law, &args.spec()).map_err(|e| e.to_string())?;
    let analytic = law.closed_form(pair.m_red, pair.r_eff, args.speed, args.tangential_speed);
    if let Some(path) = &args.plot {
        plot_loop(path, &contact, &measured, &args.units()?)?;
    }
    Ok(CollideReport { measured, analytic })
}

/// The force–overlap loop: the normal force against the overlap at every step in
/// contact, from touching (left, at zero) through the largest overlap and back, one
/// marker per step. The flags are in SI; a `--law` file may declare its `units`.
fn plot_loop(
    path: &std::path::Path,
    contact: &ContactSpec,
    m: &CollisionMeasurement,
    units: &Units,
) -> Result<(), String> {
    use crate::outputs::plot::{panels, Axis, Panel, Series};
    panels(
        path,
        &[Panel {
            title: format!("normal force–overlap loop: {}", contact.normal.model()),
            x: Axis::new("overlap δ", Dim::Length),
            y: Axis::new("normal force f_n, repulsive positive", Dim::Force),
            series: vec![Series::data(
                format!(
                    "engine, one marker per step ({} steps)",
                    m.loop_samples.len()
                ),
                m.loop_samples.clone(),
            )],
            include_x: vec![0.0],
            include_y: vec![0.0],
        }],
        units,
    )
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
    s += &row(
        "zero_force_overlap [m]",
        Some(m.zero_force_overlap),
        a.zero_force_overlap,
    );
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
