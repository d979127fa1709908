//! The accuracy file: a scene without `[[stage]]` (particles, `[contact]`, preparation
//! by pressure) plus `[accuracy]` (seeds, the strain of the triaxial compression, the
//! values of each knob, their default, the combinations and the collision set),
//! validated before anything runs; and the settings it asks for.

use crate::scene::{invalid, Direction, Path as LoadPath, Scene, Stage};
use grainlaw_rve::system::MIN_STEPS_PER_CONTACT;
use serde::Deserialize;
use std::collections::BTreeSet;

/// Most seeds an accuracy file may ask for.
pub const MAX_SEEDS: usize = 1000;

/// The engine's Verlet skin by default, as a fraction of the largest diameter.
pub fn default_skin() -> f64 {
    grainlaw_rve::Options::default().skin_fraction
}

/// A knob of the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Knob {
    /// Steps per shortest contact duration: dt = t_c / value.
    StepsPerContact,
    /// The neighbour list's Verlet skin, a fraction of the largest diameter.
    Skin,
    /// Particles in the cell.
    Particles,
    /// Nominal inertial number of the compression, ε̇ d̄ sqrt(ρ/p₀).
    InertialNumber,
}

pub const KNOBS: [Knob; 4] = [
    Knob::StepsPerContact,
    Knob::Skin,
    Knob::Particles,
    Knob::InertialNumber,
];

impl Knob {
    pub fn name(self) -> &'static str {
        match self {
            Knob::StepsPerContact => "steps_per_contact",
            Knob::Skin => "skin",
            Knob::Particles => "particles",
            Knob::InertialNumber => "inertial_number",
        }
    }

    /// The value of this knob in a setting.
    pub fn of(self, s: &Setting) -> f64 {
        match self {
            Knob::StepsPerContact => s.steps_per_contact,
            Knob::Skin => s.skin,
            Knob::Particles => s.particles as f64,
            Knob::InertialNumber => s.inertial_number,
        }
    }

    /// `s` with this knob at `v`.
    pub fn set(self, s: &Setting, v: f64) -> Setting {
        let mut t = *s;
        match self {
            Knob::StepsPerContact => t.steps_per_contact = v,
            Knob::Skin => t.skin = v,
            Knob::Particles => t.particles = v as usize,
            Knob::InertialNumber => t.inertial_number = v,
        }
        t
    }

    /// The converged end of a list of values: the finest time step, the largest skin
    /// (results should not depend on it at all: the rebuild criterion is exact), the
    /// largest system, the slowest compression.
    pub fn converged(self, values: &[f64]) -> f64 {
        let fold = |f: fn(f64, f64) -> f64, start| values.iter().copied().fold(start, f);
        match self {
            Knob::InertialNumber => fold(f64::min, f64::INFINITY),
            _ => fold(f64::max, f64::NEG_INFINITY),
        }
    }
}

/// One setting of the four knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    pub steps_per_contact: f64,
    pub skin: f64,
    pub particles: usize,
    pub inertial_number: f64,
}

/// A setting's identity (exact values), to run each setting once.
pub type Key = (u64, u64, usize, u64);

impl Setting {
    pub fn key(&self) -> Key {
        (
            self.steps_per_contact.to_bits(),
            self.skin.to_bits(),
            self.particles,
            self.inertial_number.to_bits(),
        )
    }

    /// `steps_per_contact = 50, skin = 0.1, particles = 500, inertial_number = 0.001`.
    pub fn label(&self) -> String {
        KNOBS
            .iter()
            .map(|k| format!("{} = {}", k.name(), k.of(self)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// A relative cost, to start the longest runs first: particles × steps.
    pub fn cost(&self) -> f64 {
        self.particles as f64 * self.steps_per_contact / self.inertial_number
    }
}

/// `[accuracy.default]`: the setting every knob varies around.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DefaultTable {
    steps_per_contact: Option<f64>,
    skin: Option<f64>,
    particles: Option<usize>,
    inertial_number: Option<f64>,
}

/// Lists of knob values (`[accuracy]` and each `[[accuracy.combination]]`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Lists {
    #[serde(default)]
    steps_per_contact: Vec<f64>,
    #[serde(default)]
    skin: Vec<f64>,
    #[serde(default)]
    particles: Vec<usize>,
    #[serde(default)]
    inertial_number: Vec<f64>,
}

impl Lists {
    fn get(&self, k: Knob) -> Vec<f64> {
        match k {
            Knob::StepsPerContact => self.steps_per_contact.clone(),
            Knob::Skin => self.skin.clone(),
            Knob::Particles => self.particles.iter().map(|&n| n as f64).collect(),
            Knob::InertialNumber => self.inertial_number.clone(),
        }
    }
}

fn default_phases() -> usize {
    8
}

fn default_speed() -> f64 {
    grainlaw_rve::TimeStepPolicy::default().reference_speed
}

/// `[accuracy.collision]`: the binary-collision set of the time-step knob.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionSet {
    /// Onset phases per time step, evenly in [0, 1): where inside a step the spheres
    /// touch (the collision's "seeds").
    #[serde(default = "default_phases")]
    pub phases: usize,
    /// Head-on approach speed of the two mean spheres.
    #[serde(default = "default_speed")]
    pub speed: f64,
}

impl Default for CollisionSet {
    fn default() -> Self {
        CollisionSet {
            phases: default_phases(),
            speed: default_speed(),
        }
    }
}

fn default_strain() -> f64 {
    0.03
}

/// `[accuracy]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AccuracyTable {
    seeds: usize,
    #[serde(default = "default_strain")]
    strain: f64,
    // Not `#[serde(flatten)]` of a `Lists`: serde cannot deny unknown fields then.
    #[serde(default)]
    steps_per_contact: Vec<f64>,
    #[serde(default)]
    skin: Vec<f64>,
    #[serde(default)]
    particles: Vec<usize>,
    #[serde(default)]
    inertial_number: Vec<f64>,
    #[serde(default)]
    default: DefaultTable,
    #[serde(rename = "combination", default)]
    combinations: Vec<Lists>,
    #[serde(default)]
    collision: CollisionSet,
}

/// A grid of two or more knobs (the others at their default).
#[derive(Clone, Debug)]
pub struct Combination {
    pub knobs: Vec<Knob>,
    pub settings: Vec<Setting>,
}

impl Combination {
    /// `steps_per_contact+inertial_number`.
    pub fn name(&self) -> String {
        self.knobs
            .iter()
            .map(|k| k.name())
            .collect::<Vec<_>>()
            .join("+")
    }

    /// `20+0.0001` for a setting of the grid.
    pub fn value(&self, s: &Setting) -> String {
        self.knobs
            .iter()
            .map(|k| k.of(s).to_string())
            .collect::<Vec<_>>()
            .join("+")
    }
}

/// A parsed, validated accuracy file.
#[derive(Clone, Debug)]
pub struct AccuracyFile {
    /// The base scene, with the one triaxial stage (its rate is set per run).
    pub base: Scene,
    pub seeds: usize,
    /// Axial strain of the drained triaxial compression.
    pub strain: f64,
    pub default: Setting,
    /// Per knob ([`KNOBS`] order) its values, sorted; `[default]` when not varied.
    pub values: Vec<Vec<f64>>,
    pub combinations: Vec<Combination>,
    pub collision: CollisionSet,
    /// The file as run.
    pub text: String,
}

fn check(ok: bool, field: &str, value: impl std::fmt::Display, valid: &str) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(invalid(field, value, valid))
    }
}

/// The valid range of a knob's values.
fn check_value(k: Knob, field: &str, v: f64) -> Result<(), String> {
    match k {
        Knob::StepsPerContact => check(
            v.is_finite() && (MIN_STEPS_PER_CONTACT..=1e5).contains(&v),
            field,
            v,
            "10 ..= 1e5 (dt = t_c / value; below t_c/10 a dense packing is unstable)",
        ),
        Knob::Skin => check(
            v.is_finite() && v > 0.0 && v <= 2.0,
            field,
            v,
            "> 0 and <= 2 (a fraction of the largest diameter)",
        ),
        Knob::Particles => check(
            (20.0..=1e7).contains(&v),
            field,
            v,
            "20 ..= 1e7 (fewer make a cell narrower than two contact ranges)",
        ),
        Knob::InertialNumber => check(
            v.is_finite() && v > 0.0 && v <= 0.1,
            field,
            v,
            "> 0 and <= 0.1 (quasi-static below 1e-3)",
        ),
    }
}

/// The values of one list: each valid, none twice.
fn check_list(k: Knob, field: &str, values: &[f64]) -> Result<(), String> {
    let mut seen = BTreeSet::new();
    for &v in values {
        check_value(k, &format!("{field}[]"), v)?;
        if !seen.insert(v.to_bits()) {
            return Err(invalid(&format!("{field}[]"), v, "each value once"));
        }
    }
    Ok(())
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

impl AccuracyFile {
    pub fn from_toml(text: &str) -> Result<AccuracyFile, String> {
        let mut table: toml::Table = text.parse().map_err(|e| format!("accuracy file: {e}"))?;
        let accuracy = table.remove("accuracy").ok_or(
            "accuracy file: no [accuracy] table (seeds, strain, steps_per_contact = [...], \
             skin = [...], particles = [...], inertial_number = [...])",
        )?;
        if table.contains_key("stage") {
            return Err(
                "accuracy file: [[stage]] is not used in an accuracy file; the \
                        test is a drained triaxial compression to [accuracy] strain"
                    .into(),
            );
        }
        let a: AccuracyTable = accuracy
            .try_into()
            .map_err(|e| format!("accuracy file, [accuracy]: {e}"))?;
        let mut base = Scene::parse_table(table).map_err(|e| format!("accuracy file: {e}"))?;
        check(
            (2..=MAX_SEEDS).contains(&a.seeds),
            "accuracy.seeds",
            a.seeds,
            "2 ..= 1000 (a standard error over the seeds needs at least two)",
        )?;
        check(
            a.strain.is_finite() && a.strain > 0.0 && a.strain <= 0.5,
            "accuracy.strain",
            a.strain,
            "> 0 and <= 0.5 (axial strain of the triaxial compression)",
        )?;
        let p0 = match (base.preparation.pressure, base.preparation.volume_fraction) {
            (Some(p), None) => p,
            _ => {
                return Err(invalid(
                    "preparation.volume_fraction",
                    "given",
                    "none: an accuracy file prepares by pressure (the inertial number \
                     is taken at the preparation pressure, and the triaxial test holds it \
                     laterally)",
                ))
            }
        };
        if let Some(p) = &base.preparation.load {
            return Err(invalid(
                "preparation.load",
                p.display(),
                "none: the report prepares one packing per system size and seed itself",
            ));
        }
        if base.time_step.dt.is_some() {
            return Err(invalid(
                "time_step.dt",
                "given",
                "none: the time step is a knob ([accuracy] steps_per_contact)",
            ));
        }
        let lists = Lists {
            steps_per_contact: a.steps_per_contact.clone(),
            skin: a.skin.clone(),
            particles: a.particles.clone(),
            inertial_number: a.inertial_number.clone(),
        };
        let d = &a.default;
        let default = Setting {
            steps_per_contact: d
                .steps_per_contact
                .unwrap_or(base.time_step.steps_per_contact),
            skin: d.skin.unwrap_or_else(default_skin),
            particles: d.particles.unwrap_or(base.particles.count),
            inertial_number: d.inertial_number.unwrap_or(1e-3),
        };
        let mut values = Vec::new();
        for k in KNOBS {
            let field = format!("accuracy.{}", k.name());
            check_value(k, &format!("accuracy.default.{}", k.name()), k.of(&default))?;
            let list = lists.get(k);
            check_list(k, &field, &list)?;
            if list.is_empty() {
                values.push(vec![k.of(&default)]);
                continue;
            }
            if !list.contains(&k.of(&default)) {
                return Err(invalid(
                    &field,
                    format!("{list:?}"),
                    &format!(
                        "a list holding the default {} = {} (accuracy.default, else the \
                         scene's), so that the default run is a point of every curve",
                        k.name(),
                        k.of(&default)
                    ),
                ));
            }
            values.push(sorted(list));
        }
        let mut combinations = Vec::new();
        for (c, lists) in a.combinations.iter().enumerate() {
            let field = |k: Knob| format!("accuracy.combination[{c}].{}", k.name());
            let knobs: Vec<Knob> = KNOBS
                .into_iter()
                .filter(|&k| !lists.get(k).is_empty())
                .collect();
            if knobs.len() < 2 {
                return Err(invalid(
                    &format!("accuracy.combination[{c}]"),
                    format!("{} knob(s)", knobs.len()),
                    "two or more knobs with values, e.g. steps_per_contact = [10, 20] and \
                     inertial_number = [1e-2, 1e-4]",
                ));
            }
            let mut settings = vec![default];
            for &k in &knobs {
                let list = sorted(lists.get(k));
                check_list(k, &field(k), &list)?;
                settings = settings
                    .iter()
                    .flat_map(|s| list.iter().map(move |&v| k.set(s, v)))
                    .collect();
            }
            combinations.push(Combination { knobs, settings });
        }
        let col = &a.collision;
        check(
            (2..=100).contains(&col.phases),
            "accuracy.collision.phases",
            col.phases,
            "2 ..= 100 (onset phases per time step)",
        )?;
        check(
            col.speed.is_finite() && col.speed > 0.0,
            "accuracy.collision.speed",
            col.speed,
            "> 0, finite",
        )?;
        base.stages = vec![Stage {
            name: "triaxial compression".into(),
            path: LoadPath::Triaxial,
            direction: Direction::Loading,
            rate: 1e-5,
            strain: Some(a.strain),
            ..Stage::default()
        }];
        base.output.plot = false;
        let file = AccuracyFile {
            base,
            seeds: a.seeds,
            strain: a.strain,
            default,
            values,
            combinations,
            collision: a.collision.clone(),
            text: text.to_string(),
        };
        // Every setting's scene is a valid scene, and its rate within the scene's range.
        for s in file.settings() {
            let scene = file.scene(&s, 0, None, file.nominal_rate(&s, p0)?);
            scene
                .validate()
                .map_err(|e| format!("accuracy file, setting {}: {e}", s.label()))?;
        }
        Ok(file)
    }

    /// The seed of the k-th seed's packing.
    pub fn seed(&self, k: usize) -> u64 {
        self.base.seed + k as u64
    }

    /// The settings of knob `k`, one at a time around the default, in order of value.
    pub fn knob_settings(&self, k: Knob) -> Vec<Setting> {
        let i = KNOBS.iter().position(|&x| x == k).unwrap_or(0);
        self.values[i]
            .iter()
            .map(|&v| k.set(&self.default, v))
            .collect()
    }

    /// Whether knob `k` is varied (more than its default).
    pub fn varied(&self, k: Knob) -> bool {
        let i = KNOBS.iter().position(|&x| x == k).unwrap_or(0);
        self.values[i].len() > 1
    }

    /// The run of knob `k` at its converged end, the others at their default.
    pub fn converged(&self, k: Knob) -> Setting {
        let i = KNOBS.iter().position(|&x| x == k).unwrap_or(0);
        k.set(&self.default, k.converged(&self.values[i]))
    }

    /// Every distinct setting to run, the default first.
    pub fn settings(&self) -> Vec<Setting> {
        let mut out = vec![self.default];
        let mut seen = BTreeSet::from([self.default.key()]);
        let all = KNOBS
            .iter()
            .flat_map(|&k| self.knob_settings(k))
            .chain(self.combinations.iter().flat_map(|c| c.settings.clone()));
        for s in all {
            if seen.insert(s.key()) {
                out.push(s);
            }
        }
        out
    }

    /// The system sizes to prepare.
    pub fn sizes(&self) -> Vec<usize> {
        let set: BTreeSet<usize> = self.settings().iter().map(|s| s.particles).collect();
        set.into_iter().collect()
    }

    /// The compression's strain rate (a fraction of 1/t_c, as a stage's `rate`) for the
    /// setting's inertial number at pressure `p0`: I = ε̇ d̄ sqrt(ρ/p₀) with t_c of
    /// the mean pair (the run uses the engine's own t_c, that of the lightest pair).
    fn nominal_rate(&self, s: &Setting, p0: f64) -> Result<f64, String> {
        let pair = self.base.mean_pair();
        let t_c = self
            .base
            .law()?
            .contact_time(pair.m_red, pair.r_eff, default_speed());
        Ok(rate(
            s.inertial_number,
            t_c,
            2.0 * self.base.particles.radius,
            self.base.particles.density,
            p0,
        ))
    }

    /// The scene of one run: the setting's size, time step and seed, from `load` (a
    /// prepared packing) when given, the compression at `rate`.
    pub fn scene(
        &self,
        s: &Setting,
        seed: usize,
        load: Option<&std::path::Path>,
        rate: f64,
    ) -> Scene {
        let mut scene = self.base.clone();
        scene.seed = self.seed(seed);
        scene.particles.count = s.particles;
        scene.time_step.steps_per_contact = s.steps_per_contact;
        scene.preparation.load = load.map(|p| p.to_path_buf());
        scene.stages[0].rate = rate;
        scene
    }

    /// The scene of the preparation of size `n`, seed `seed` (at the default time step).
    pub fn preparation_scene(&self, n: usize, seed: usize) -> Scene {
        let s = Knob::Particles.set(&self.default, n as f64);
        self.scene(&s, seed, None, 1e-5)
    }
}

/// The stage `rate` (a fraction of 1/t_c) of inertial number `i`:
/// ε̇ = I / (d sqrt(ρ/p)), rate = ε̇ t_c.
pub fn rate(i: f64, t_c: f64, d: f64, rho: f64, p: f64) -> f64 {
    i * t_c / (d * (rho / p).sqrt())
}
