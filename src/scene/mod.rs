//! The declarative scene of an element test (`grainlaw run SCENE.toml`): material,
//! preparation, load path, outputs. Every field has a default that works; `validate`
//! refuses a bad value with the field, the value and the valid range before anything
//! runs. Units: any consistent set (SI in the README); the defaults are the reduced units
//! of the LAMMPS benchmark (mean diameter 1, particle mass ≈ 1, k_n = 1e5).

mod condition;
pub mod generate;
mod legacy;
pub use legacy::check_contact;
mod stage;
pub mod units;

pub use condition::{largest_principal, Condition, Observed, Threshold};
pub use stage::{Component, Control, Direction, Path, Stage};
pub use units::{Dim, Units};

use grainlaw_rve::contact::{ContactSpec, MeanPair};
use grainlaw_rve::Law;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Seed of the random generation.
    pub seed: u64,
    /// Threads (0: all cores).
    pub threads: usize,
    /// What the numbers mean: `"SI"`, `"reduced"` (the default), or reduced with the
    /// SI values of its scales (`units.rs`); axis labels and NetCDF `units` follow it.
    pub units: Units,
    pub particles: ParticleSpec,
    pub contact: ContactSpec,
    pub time_step: TimeStep,
    pub preparation: Preparation,
    #[serde(rename = "stage")]
    pub stages: Vec<Stage>,
    pub output: OutputSpec,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            seed: 1,
            threads: 0,
            units: Units::default(),
            particles: ParticleSpec::default(),
            contact: ContactSpec::default(),
            time_step: TimeStep::default(),
            preparation: Preparation::default(),
            stages: vec![Stage::default()],
            output: OutputSpec::default(),
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    /// Radii uniform in [r_min, r_max] with r_max/r_min = `size_ratio`, mean `radius`.
    Uniform,
    /// ln r normal with median `radius` and standard deviation `sigma`, cut at ±3σ.
    Lognormal,
    /// `radii` with number `fractions`.
    Discrete,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ParticleSpec {
    pub count: usize,
    pub distribution: Distribution,
    pub radius: f64,
    pub size_ratio: f64,
    pub sigma: f64,
    pub radii: Vec<f64>,
    pub fractions: Vec<f64>,
    pub density: f64,
}

impl Default for ParticleSpec {
    fn default() -> Self {
        ParticleSpec {
            count: 1000,
            distribution: Distribution::Uniform,
            radius: 0.5,
            size_ratio: 1.5,
            sigma: 0.2,
            radii: Vec::new(),
            fractions: Vec::new(),
            density: 6.0 / std::f64::consts::PI,
        }
    }
}

/// The time step: by default t_c/50 of the lightest pair.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TimeStep {
    /// An explicit step (refused above t_c/steps_per_contact unless allow_large_dt).
    pub dt: Option<f64>,
    pub steps_per_contact: f64,
    /// Accept a dt down to t_c/10.
    pub allow_large_dt: bool,
}

impl Default for TimeStep {
    fn default() -> Self {
        TimeStep {
            dt: None,
            steps_per_contact: 50.0,
            allow_large_dt: false,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Preparation {
    /// Volume fraction of the random, non-overlapping start.
    pub initial_volume_fraction: f64,
    /// Compress isotropically to this mean stress p (compression positive) …
    pub pressure: Option<f64>,
    /// … or to this volume fraction (then relax at constant volume).
    pub volume_fraction: Option<f64>,
    /// Friction during preparation (0: frictionless, the common protocol).
    pub friction: f64,
    /// Largest compression strain rate, as a fraction of 1/t_c.
    pub rate: f64,
    /// Static equilibrium: kinetic / elastic energy below this …
    pub kinetic_ratio: f64,
    /// … and p within this relative distance of its target.
    pub pressure_tolerance: f64,
    /// Background damping while relaxing, as a fraction of 1/t_c (0: none).
    pub background_damping: f64,
    /// Give up relaxing after this many contact durations.
    pub max_time: f64,
    /// Run the stages even when the preparation ends short of static equilibrium (at
    /// the step cap, not jammed); by default such a run stops after the preparation
    /// with its own exit code, since a test on a gas measures nothing.
    pub allow_unconverged: bool,
    /// Start from a saved state (`DIR/prepared.data` of an earlier run) instead.
    pub load: Option<PathBuf>,
}

impl Default for Preparation {
    fn default() -> Self {
        Preparation {
            initial_volume_fraction: 0.3,
            pressure: Some(100.0),
            volume_fraction: None,
            friction: 0.0,
            rate: 1e-3,
            kinetic_ratio: 1e-4,
            pressure_tolerance: 1e-2,
            background_damping: 0.02,
            max_time: 2e4,
            allow_unconverged: false,
            load: None,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Rows of the series per stage (evenly in time).
    pub rows_per_stage: u64,
    /// VTK files per stage (0: none).
    pub vtk_per_stage: u64,
    pub parquet: bool,
    pub netcdf: bool,
    pub plot: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            rows_per_stage: 100,
            vtk_per_stage: 0,
            parquet: true,
            netcdf: true,
            plot: true,
        }
    }
}

/// A refused value: field, value, valid range.
pub fn invalid(field: &str, value: impl std::fmt::Display, valid: &str) -> String {
    format!("invalid {field} = {value} (valid: {valid})")
}

fn check(ok: bool, field: &str, value: impl std::fmt::Display, valid: &str) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(invalid(field, value, valid))
    }
}

/// A stage or the preparation may change `slot.name` only if the law has it.
fn coefficient(law: &dyn Law, field: &str, slot: &str, name: &str) -> Result<(), String> {
    let have = law.coefficients();
    if have.iter().any(|(n, _)| *n == format!("{slot}.{name}")) {
        return Ok(());
    }
    let valid: Vec<&str> = have.iter().map(|(n, _)| n.as_str()).collect();
    Err(format!(
        "{field}: the scene's contact law has no coefficient {slot}.{name} to change \
         (it has: {}){}",
        if valid.is_empty() {
            "none".to_string()
        } else {
            valid.join(", ")
        },
        if slot == "tangential" && !valid.iter().any(|n| n.starts_with("tangential.")) {
            "; friction needs a sliding law: [contact.tangential] model = \"coulomb\""
        } else {
            ""
        }
    ))
}

/// The refusal of a scene without stages, with the smallest stage that runs.
fn no_stage() -> String {
    "stage: the scene has no [[stage]]; give at least one, e.g.\n\n\
     [[stage]]\npath = \"triaxial\"\nrate = 1e-5\nstrain = 0.1\n"
        .to_string()
}

/// Each `control.C` of a stage is one of `{ rate = … }` and `{ stress = … }`: serde
/// alone would say "wanted exactly 1 element" of a pair.
fn check_controls(k: usize, stage: &toml::Value) -> Result<(), String> {
    let Some(toml::Value::Table(control)) = stage.get("control") else {
        return Ok(());
    };
    for (c, v) in control {
        let keys: Vec<&str> = match v {
            toml::Value::Table(t) => t.keys().map(String::as_str).collect(),
            _ => Vec::new(),
        };
        if keys.len() != 1 || !matches!(keys[0], "rate" | "stress") {
            return Err(invalid(
                &format!("stage[{k}].control.{c}"),
                v,
                "give either rate or stress, e.g. { rate = -1e-5 } or { stress = -100.0 }",
            ));
        }
    }
    Ok(())
}

/// A custom stage: at least one component, finite values, and a strain end only with
/// a rate-controlled component to drive it (all six stress-controlled, nothing moves
/// the driving strain and the stage would never end), unless time or until ends it.
fn check_custom(s: &Stage, f: &dyn Fn(&str) -> String) -> Result<(), String> {
    if s.control == Control::default() {
        return Err(invalid(
            &f("control"),
            "empty",
            "at least one component for a custom path",
        ));
    }
    let c = &s.control;
    let named = [
        ("xx", c.xx),
        ("yy", c.yy),
        ("zz", c.zz),
        ("yz", c.yz),
        ("xz", c.xz),
        ("xy", c.xy),
    ];
    for (name, comp) in named {
        match comp {
            Some(Component::Rate(r)) => check(
                r.is_finite() && r.abs() <= 0.1,
                &f(&format!("control.{name}.rate")),
                r,
                "|rate| <= 0.1 (a fraction of 1/t_c), finite",
            )?,
            Some(Component::Stress(x)) => check(
                x.is_finite(),
                &f(&format!("control.{name}.stress")),
                x,
                "finite",
            )?,
            None => {}
        }
    }
    let driven = named
        .iter()
        .any(|(_, comp)| matches!(comp, Some(Component::Rate(r)) if *r != 0.0));
    // `strain` has a default, so only a stage with no other end would wait for it.
    let other_end = s.time.is_some() || s.until.is_some();
    if let (Some(e), false, false) = (s.strain, driven, other_end) {
        return Err(invalid(
            &f("strain"),
            e,
            "a strain end needs a component with a non-zero rate to drive it; every \
             component of this custom stage is stress-controlled (or at rate 0), so \
             end it by time or until instead",
        ));
    }
    Ok(())
}

fn positive(field: &str, v: f64) -> Result<(), String> {
    check(v.is_finite() && v > 0.0, field, v, "> 0, finite")
}

impl Scene {
    pub fn from_toml(text: &str) -> Result<Scene, String> {
        let table: toml::Table = text.parse().map_err(|e| format!("scene: {e}"))?;
        Scene::from_table(table)
    }

    /// A scene from its parsed TOML table; an old-form `[contact]` is refused with the
    /// new form, and a `model` that names no law with the valid names.
    pub fn from_table(table: toml::Table) -> Result<Scene, String> {
        // One rule for a missing and an empty stage list: both refused, since a
        // default stage would run a long test nobody asked for. Checked last, so an
        // unknown or bad field is named first.
        let has_stages = table.contains_key("stage");
        let scene = Scene::parse_table(table)?;
        scene.validate()?;
        if !has_stages {
            return Err(no_stage());
        }
        Ok(scene)
    }

    /// The same, not validated yet (a sweep validates each of its states' scenes).
    pub fn parse_table(table: toml::Table) -> Result<Scene, String> {
        if let Some(contact) = table.get("contact") {
            legacy::check_contact(contact)?;
        }
        // Checked before serde, which would only say that no form matched.
        Units::from_value(table.get("units"))?;
        if let Some(toml::Value::Array(stages)) = table.get("stage") {
            for (k, stage) in stages.iter().enumerate() {
                check_controls(k, stage)?;
            }
        }
        toml::Value::Table(table)
            .try_into()
            .map_err(|e| format!("scene: {e}"))
    }

    /// Every check that can be made before running.
    pub fn validate(&self) -> Result<(), String> {
        let p = &self.particles;
        check(
            (2..=10_000_000).contains(&p.count),
            "particles.count",
            p.count,
            "2 ..= 1e7",
        )?;
        positive("particles.radius", p.radius)?;
        positive("particles.density", p.density)?;
        // Checked whatever the distribution: an unused field is still written back
        // into the summary and the NetCDF attributes.
        positive("particles.size_ratio", p.size_ratio)?;
        check(
            p.sigma.is_finite() && p.sigma >= 0.0,
            "particles.sigma",
            p.sigma,
            ">= 0, finite",
        )?;
        for (field, v) in [
            ("particles.radii[]", &p.radii),
            ("particles.fractions[]", &p.fractions),
        ] {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(invalid(field, x, "finite"));
            }
        }
        match p.distribution {
            Distribution::Uniform => check(
                p.size_ratio.is_finite() && (1.0..=20.0).contains(&p.size_ratio),
                "particles.size_ratio",
                p.size_ratio,
                "1 ..= 20 (w = r_max/r_min)",
            )?,
            Distribution::Lognormal => check(
                p.sigma.is_finite() && (0.0..=1.0).contains(&p.sigma),
                "particles.sigma",
                p.sigma,
                "0 ..= 1",
            )?,
            Distribution::Discrete => {
                check(
                    !p.radii.is_empty() && p.radii.len() == p.fractions.len(),
                    "particles.radii",
                    format!("{:?} with fractions {:?}", p.radii, p.fractions),
                    "one fraction per radius, at least one radius",
                )?;
                for r in &p.radii {
                    positive("particles.radii[]", *r)?;
                }
                for f in &p.fractions {
                    check(
                        f.is_finite() && *f >= 0.0,
                        "particles.fractions[]",
                        f,
                        ">= 0",
                    )?;
                }
                positive("sum of particles.fractions", p.fractions.iter().sum())?;
            }
        }
        let law = self.law()?;
        let mu = |field: &str, v: f64| check(v.is_finite() && v >= 0.0, field, v, ">= 0, finite");
        if let Some(dt) = self.time_step.dt {
            positive("time_step.dt", dt)?;
        }
        check(
            self.time_step.steps_per_contact.is_finite()
                && self.time_step.steps_per_contact >= 10.0,
            "time_step.steps_per_contact",
            self.time_step.steps_per_contact,
            ">= 10",
        )?;
        let pr = &self.preparation;
        check(
            pr.initial_volume_fraction > 0.0 && pr.initial_volume_fraction <= 0.4,
            "preparation.initial_volume_fraction",
            pr.initial_volume_fraction,
            "0 < φ0 <= 0.4 (random non-overlapping insertion)",
        )?;
        match (pr.pressure, pr.volume_fraction) {
            (Some(p), None) => positive("preparation.pressure", p)?,
            (None, Some(phi)) => check(
                phi > pr.initial_volume_fraction && phi < 0.75,
                "preparation.volume_fraction",
                phi,
                "above preparation.initial_volume_fraction and below 0.75",
            )?,
            _ => {
                return Err(
                    "preparation: give exactly one of pressure and volume_fraction".to_string(),
                )
            }
        }
        mu("preparation.friction", pr.friction)?;
        if pr.friction > 0.0 {
            coefficient(&*law, "preparation.friction", "tangential", "friction")?;
        }
        positive("preparation.rate", pr.rate)?;
        check(
            pr.rate <= 0.1,
            "preparation.rate",
            pr.rate,
            "<= 0.1 (a fraction of 1/t_c)",
        )?;
        positive("preparation.kinetic_ratio", pr.kinetic_ratio)?;
        positive("preparation.pressure_tolerance", pr.pressure_tolerance)?;
        check(
            pr.background_damping.is_finite() && (0.0..=1.0).contains(&pr.background_damping),
            "preparation.background_damping",
            pr.background_damping,
            "0 ..= 1 (a fraction of 1/t_c)",
        )?;
        positive("preparation.max_time", pr.max_time)?;
        if self.stages.is_empty() {
            return Err(no_stage());
        }
        for (k, s) in self.stages.iter().enumerate() {
            let f = |name: &str| format!("stage[{k}].{name}");
            positive(&f("rate"), s.rate)?;
            check(
                s.rate <= 0.1,
                &f("rate"),
                s.rate,
                "<= 0.1 (a fraction of 1/t_c)",
            )?;
            if let Some(e) = s.strain {
                positive(&f("strain"), e)?;
            }
            if let Some(t) = s.time {
                positive(&f("time"), t)?;
            }
            if let Some(u) = &s.until {
                Condition::parse(u).map_err(|e| format!("{}: {e}", f("until")))?;
            }
            check(
                s.strain.is_some() || s.time.is_some() || s.until.is_some(),
                &f("strain"),
                "none",
                "an end: strain, time or until",
            )?;
            if s.cycles > 0 {
                check(
                    s.strain.is_some(),
                    &f("cycles"),
                    s.cycles,
                    "cycles need a strain amplitude (strain)",
                )?;
            }
            if let Some(mu_s) = s.friction {
                mu(&f("friction"), mu_s)?;
                coefficient(&*law, &f("friction"), "tangential", "friction")?;
            }
            for (slot, values) in &s.contact {
                for (name, value) in values {
                    let field = f(&format!("contact.{slot}.{name}"));
                    coefficient(&*law, &field, slot, name)?;
                    check(value.is_finite(), &field, value, "finite")?;
                }
            }
            if let Some(l) = s.lateral_stress {
                positive(&f("lateral_stress"), l)?;
            }
            if s.path == Path::Custom {
                check_custom(s, &f)?;
            } else if s.control != Control::default() {
                // Only a custom path reads `control`: anything else would be ignored.
                return Err(invalid(
                    &f("control"),
                    format!("given for path {:?}", s.path),
                    "only with path = \"custom\"",
                ));
            }
        }
        check(
            (1..=1_000_000).contains(&self.output.rows_per_stage),
            "output.rows_per_stage",
            self.output.rows_per_stage,
            "1 ..= 1e6",
        )?;
        Ok(())
    }

    /// The reference pair the contact law is built for: two spheres of the mean radius
    /// and the density of the particles.
    pub fn mean_pair(&self) -> MeanPair {
        MeanPair::of_spheres(self.particles.radius, self.particles.density)
    }

    /// The scene's contact law, validated, for its mean pair.
    pub fn law(&self) -> Result<Box<dyn Law>, String> {
        self.contact
            .build(&self.mean_pair())
            .map_err(|e| e.to_string())
    }
}
