//! The declarative scene of an element test (`grainlaw run SCENE.toml`): material,
//! preparation, load path, outputs. Every field has a default that works; `validate`
//! refuses a bad value with the field, the value and the valid range before anything
//! runs. Units: any consistent set (SI in the README); the defaults are the reduced units
//! of the LAMMPS benchmark (mean diameter 1, particle mass ≈ 1, k_n = 1e5).

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Seed of the random generation.
    pub seed: u64,
    /// Threads (0: all cores).
    pub threads: usize,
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

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum NormalModel {
    Linear,
    Hertz,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSpec {
    pub normal: NormalModel,
    /// Linear: k_n. Ignored when `contact_time` is given.
    pub stiffness: f64,
    /// Linear: contact duration of the mean pair, with `restitution` (MercuryDPM's
    /// parameterisation); replaces `stiffness`.
    pub contact_time: Option<f64>,
    /// Normal restitution of the mean pair (sets the dashpot).
    pub restitution: f64,
    /// Hertz: Young's modulus and Poisson ratio.
    pub youngs: f64,
    pub poisson: f64,
    /// Static friction μ_s of the tests (stages may change it).
    pub friction: f64,
    /// Dynamic friction μ_d (default: μ_s).
    pub dynamic_friction: Option<f64>,
    /// k_t / k_n (Hertz: of the tangent stiffness at δ = 1 % of the mean radius).
    pub tangential_stiffness_ratio: f64,
    /// Tangential dashpot as a fraction of the normal one.
    pub tangential_damping_ratio: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec {
            normal: NormalModel::Linear,
            stiffness: 1e5,
            contact_time: None,
            restitution: 0.5,
            youngs: 1e7,
            poisson: 0.3,
            friction: 0.5,
            dynamic_friction: None,
            tangential_stiffness_ratio: 2.0 / 7.0,
            tangential_damping_ratio: 0.0,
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
            load: None,
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Path {
    /// All three axes at the same rate (compression, or decompression).
    Isotropic,
    /// Uniaxial strain along z (lateral strains zero): compression, or tension.
    Oedometric,
    /// Axial strain along z, constant lateral stress σ_xx = σ_yy (servo).
    Triaxial,
    /// L_xy = γ̇ (x velocity grows with y), other components fixed.
    SimpleShear,
    /// Isochoric: L_xx = +rate, L_yy = −rate.
    PureShear,
    /// Axial compression along z with L_xx = L_yy = −L_zz/2 (volume constant).
    ConstantVolume,
    /// Per-component control given in `control`.
    Custom,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Compression (isotropic, oedometric, triaxial, constant volume) or positive shear.
    Loading,
    /// Decompression, tension, extension, or negative shear.
    Unloading,
}

/// One component of the mixed control: a strain rate, or a stress target.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Component {
    /// Prescribed velocity-gradient component.
    Rate(f64),
    /// Target Cauchy stress component (tension positive), held by the servo.
    Stress(f64),
}

/// Control of the six independent components (upper-triangular velocity gradient).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Control {
    pub xx: Option<Component>,
    pub yy: Option<Component>,
    pub zz: Option<Component>,
    pub yz: Option<Component>,
    pub xz: Option<Component>,
    pub xy: Option<Component>,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Stage {
    pub name: String,
    pub path: Path,
    pub direction: Direction,
    /// Driving strain rate, as a fraction of 1/t_c (quasi-static: I < 1e-3).
    pub rate: f64,
    /// Triaxial: lateral stress (compression positive); default: the lateral stress at
    /// the stage start.
    /// Simple shear: optional constant normal stress σ_yy (compression positive).
    pub lateral_stress: Option<f64>,
    /// End when the driving strain of the stage reaches this (logarithmic; shear: γ).
    pub strain: Option<f64>,
    /// … or after this time.
    pub time: Option<f64>,
    /// … or when a condition holds: `p >= 200`, `phi <= 0.6`, `q/p > 0.5`.
    pub until: Option<String>,
    /// Cyclic: reverse the driving rate this many times at ±strain (0: monotonic).
    pub cycles: u32,
    /// Set μ_s (and μ_d) at the stage start.
    pub friction: Option<f64>,
    /// Custom path: per-component control.
    pub control: Control,
}

impl Default for Stage {
    fn default() -> Self {
        Stage {
            name: String::new(),
            path: Path::Triaxial,
            direction: Direction::Loading,
            rate: 1e-5,
            lateral_stress: None,
            strain: Some(0.1),
            time: None,
            until: None,
            cycles: 0,
            friction: None,
            control: Control::default(),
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

fn positive(field: &str, v: f64) -> Result<(), String> {
    check(v.is_finite() && v > 0.0, field, v, "> 0, finite")
}

impl Scene {
    pub fn from_toml(text: &str) -> Result<Scene, String> {
        let scene: Scene = toml::from_str(text).map_err(|e| format!("scene: {e}"))?;
        scene.validate()?;
        Ok(scene)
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
        let c = &self.contact;
        match c.normal {
            NormalModel::Linear => {
                positive("contact.stiffness", c.stiffness)?;
                if let Some(t) = c.contact_time {
                    positive("contact.contact_time", t)?;
                }
            }
            NormalModel::Hertz => {
                positive("contact.youngs", c.youngs)?;
                check(
                    c.poisson.is_finite() && (-1.0..0.5).contains(&c.poisson),
                    "contact.poisson",
                    c.poisson,
                    "-1 ..< 0.5",
                )?;
            }
        }
        check(
            c.restitution.is_finite() && c.restitution > 0.0 && c.restitution <= 1.0,
            "contact.restitution",
            c.restitution,
            "0 < e <= 1",
        )?;
        let mu = |field: &str, v: f64| {
            check(
                v.is_finite() && (0.0..=10.0).contains(&v),
                field,
                v,
                "0 ..= 10",
            )
        };
        mu("contact.friction", c.friction)?;
        if let Some(d) = c.dynamic_friction {
            mu("contact.dynamic_friction", d)?;
            check(
                d <= c.friction,
                "contact.dynamic_friction",
                d,
                "<= contact.friction (μ_d <= μ_s)",
            )?;
        }
        check(
            c.tangential_stiffness_ratio.is_finite() && c.tangential_stiffness_ratio > 0.0,
            "contact.tangential_stiffness_ratio",
            c.tangential_stiffness_ratio,
            "> 0 (2/7 for equal normal and tangential frequencies)",
        )?;
        check(
            c.tangential_damping_ratio.is_finite() && c.tangential_damping_ratio >= 0.0,
            "contact.tangential_damping_ratio",
            c.tangential_damping_ratio,
            ">= 0",
        )?;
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
        check(
            !self.stages.is_empty(),
            "stage",
            "none",
            "at least one [[stage]]",
        )?;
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
                crate::control::Condition::parse(u).map_err(|e| format!("{}: {e}", f("until")))?;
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
            }
            if let Some(l) = s.lateral_stress {
                positive(&f("lateral_stress"), l)?;
            }
            if s.path == Path::Custom && s.control == Control::default() {
                return Err(invalid(
                    &f("control"),
                    "empty",
                    "at least one component for a custom path",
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

    /// Largest friction coefficient anywhere in the scene (decides whether the kernel
    /// needs the tangential law at all).
    pub fn max_friction(&self) -> f64 {
        self.stages
            .iter()
            .filter_map(|s| s.friction)
            .chain([self.contact.friction, self.preparation.friction])
            .fold(0.0, f64::max)
    }
}
