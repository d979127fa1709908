//! The element-test driver: preparation and stages of a scene on one RVE, with mixed
//! control and energy bookkeeping, recording the series rows.

use super::checkpoint::{self, Checkpointing, Position, Saved};
use super::control::{log_strain, stage_control, Ctl, Servo, StageControl, SLOTS};
use super::network::{law_temperature, Network, PlasticReadout};
use crate::scene::generate::random_packing;
use crate::scene::{largest_principal, Condition, Observed, Scene, Stage};
use grainlaw_cg::invariants::{mean_stress, sym, COMPONENTS};
use grainlaw_cg::Tensors;
use grainlaw_rve::contact::Dissipation;
use grainlaw_rve::packing::Packing;
use grainlaw_rve::{Options, Rve, TimeStepPolicy};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Inertial number above which a test is not quasi-static.
pub const QUASI_STATIC_INERTIAL_NUMBER: f64 = 1e-3;

/// One reported state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Row {
    pub stage: usize,
    pub step: u64,
    pub time: f64,
    pub strain: Matrix3<f64>,
    pub tensors: Tensors,
    /// The servo's stress at this row (symmetric), for the check that it is the reported one.
    pub servo_stress: Matrix3<f64>,
    pub kinetic_energy: f64,
    pub elastic_energy: f64,
    pub dissipated_energy: f64,
    pub input_work: f64,
    /// What the contacts dissipated since the preparation, by mechanism (each law's
    /// own account, independent of `dissipated_energy`).
    pub dissipation: Dissipation,
    /// W − ΔK − ΔE − Σ D since the preparation: what the bookkeeping does not close
    /// (the integrator's O(dt²) error).
    pub energy_balance_error: f64,
    pub inertial_number: f64,
    /// Fraction of the contacts whose normal force is attractive.
    pub adhesive_fraction: f64,
    /// Mean plastic overlap δ0 of the touching contacts (NaN: the law has none the
    /// snapshot can give, see [`PlasticReadout`]).
    pub mean_plastic_overlap: f64,
    /// The law's temperature as the stage set it (NaN: the law has none).
    pub temperature: f64,
    /// max(p, (1/3V) Σ |f·l|): the stress scale of the inertial number and of the
    /// stress tracking, positive also where a cohesive sample carries p ≈ 0.
    pub stress_scale: f64,
}

/// The state at the end of a stage (or of the preparation).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct After {
    pub volume_fraction: f64,
    /// 2 N_c/N.
    pub coordination: f64,
    pub adhesive_fraction: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_plastic_overlap: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
}

impl After {
    fn of(row: &Row) -> After {
        let finite = |x: f64| x.is_finite().then_some(x);
        After {
            volume_fraction: row.tensors.volume_fraction,
            coordination: row.tensors.coordination,
            adhesive_fraction: row.adhesive_fraction,
            mean_plastic_overlap: finite(row.mean_plastic_overlap),
            temperature: finite(row.temperature),
        }
    }
}

/// How a stage ended.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageReport {
    pub name: String,
    pub steps: u64,
    pub end: String,
    pub max_inertial_number: f64,
    /// Per stress-controlled component (xx … xy): the largest |σ − σ*| over the
    /// stage's rows after its first tenth, relative to max(|σ*|, p).
    #[serde(skip_serializing_if = "BTreeMap::is_empty", default)]
    pub stress_tracking_error: BTreeMap<String, f64>,
    /// The state the stage left (None: the stage failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub after: Option<After>,
    /// Test stages: the largest principal stress σ_1 reached (tension positive, checked
    /// every 20 steps) — the tensile strength when positive; ≤ 0: never in tension …
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tensile_strength: Option<f64>,
    /// … and the stage's driving strain where it was reached.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strain_at_peak: Option<f64>,
    /// The driving strain where a condition relative to the peak (`failure`,
    /// `… < F * peak`) ended the stage.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strain_at_failure: Option<f64>,
}

/// A stress target missed by more than this (relative) is warned about.
pub const STRESS_TRACKING_TOLERANCE: f64 = 1e-2;

/// The end of a preparation that reached static equilibrium; any other end says what
/// stopped it instead (step cap, interrupted, not jammed).
pub const EQUILIBRIUM: &str = "equilibrium";

impl StageReport {
    /// The report of a stage that a failed step ended.
    pub fn failed(name: &str, steps: u64, error: &str) -> Self {
        StageReport {
            name: name.to_string(),
            steps,
            end: format!("failed: {error}"),
            max_inertial_number: f64::NAN,
            stress_tracking_error: BTreeMap::new(),
            after: None,
            tensile_strength: None,
            strain_at_peak: None,
            strain_at_failure: None,
        }
    }

    /// Whether this (preparation) report ended in static equilibrium.
    pub fn is_equilibrium(&self) -> bool {
        self.end == EQUILIBRIUM
    }

    /// Whether Ctrl-C or SIGTERM ended it (the preparation's end says more after it).
    pub fn is_interrupted(&self) -> bool {
        self.end == "interrupted" || self.end.starts_with("interrupted (")
    }
}

/// Progress: (stage label, fraction done or None, driving strain).
pub type ProgressFn<'a> = dyn FnMut(&str, Option<f64>, f64) + 'a;

#[derive(Clone)]
pub struct Experiment {
    /// The RVE, type-erased: the driver is compiled once for every contact law.
    pub sys: Box<dyn Rve>,
    pub scene: Scene,
    mean_diameter: f64,
    stress_contact: Matrix3<f64>,
    stress_kinetic: Matrix3<f64>,
    fluctuation_power: f64,
    input_work: f64,
    contact_work: f64,
    elastic_reference: f64,
    kinetic_reference: f64,
    dissipation_reference: Dissipation,
    integrated: [f64; 6],
    pub rows: Vec<Row>,
    pub warnings: Vec<String>,
    pub stages: Vec<StageReport>,
    pub stop: Arc<AtomicBool>,
    /// VTK output: folder and every how many rows of a stage (None: off).
    pub vtk: Option<(std::path::PathBuf, u64)>,
    vtk_frames: usize,
    rows_in_stage: u64,
    /// The law's temperature now (a stage may set it), if it has one.
    temperature: Option<f64>,
    plastic: Option<PlasticReadout>,
    /// Checkpoints for `--resume` (None: none written).
    pub checkpoint: Option<Checkpointing>,
}

/// The driver's part of a checkpoint: every field of an [`Experiment`] that the run
/// changes (the scene, the stop flag, the outputs' folder and the plastic readout come
/// from the scene and the command again).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriverState {
    mean_diameter: f64,
    stress_contact: Matrix3<f64>,
    stress_kinetic: Matrix3<f64>,
    fluctuation_power: f64,
    input_work: f64,
    contact_work: f64,
    elastic_reference: f64,
    kinetic_reference: f64,
    dissipation_reference: Dissipation,
    integrated: [f64; 6],
    rows: Vec<Row>,
    warnings: Vec<String>,
    stages: Vec<StageReport>,
    vtk_frames: usize,
    rows_in_stage: u64,
    temperature: Option<f64>,
}

/// The preparation loop's own state between two steps.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PrepProgress {
    servo: Servo,
    /// Holding the volume and relaxing (not compressing).
    holding: bool,
    steps: u64,
    /// φ at the start, for the progress bar.
    phi0: f64,
}

impl PrepProgress {
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

/// A stage loop's own state between two steps: the controls as resolved at the
/// stage's start (a triaxial stage's lateral stress is the stress it started from),
/// the servo, the cycle's direction, and what the report gathers along the way.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageProgress {
    control: StageControl,
    servo: Servo,
    /// The controls now (a cyclic stage reverses the rates).
    slots: [Ctl; 6],
    start_time: f64,
    steps: u64,
    sign: f64,
    reversals: u32,
    max_inertial: f64,
    tracking: [f64; 6],
    tracking_intact: [f64; 6],
    intact_rows: u64,
    peak_tension: (f64, f64),
    until_peak: f64,
    strain_at_failure: Option<f64>,
    settled_at: Option<f64>,
    transit: bool,
}

impl StageProgress {
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

impl Experiment {
    /// The initial packing (random, or the saved state) in a system with the scene's
    /// contact law.
    pub fn new(scene: &Scene, stop: Arc<AtomicBool>) -> Result<Self, String> {
        let law = scene.law()?;
        let pack = match &scene.preparation.load {
            Some(path) => Packing::read_lammps_data(path)
                .map_err(|e| format!("preparation.load = {}: {e}", path.display()))?,
            None => random_packing(
                &scene.particles,
                scene.preparation.initial_volume_fraction,
                scene.seed,
            )?,
        };
        let n = pack.particles.len() as f64;
        let mean_diameter = 2.0 * pack.particles.radius.iter().sum::<f64>() / n;
        let ts = &scene.time_step;
        let options = Options {
            time_step: TimeStepPolicy {
                dt: ts.dt,
                steps_per_contact: ts.steps_per_contact,
                allow_large_dt: ts.allow_large_dt,
                ..TimeStepPolicy::default()
            },
            ..Options::default()
        };
        let sys = law
            .system(pack.particles, pack.cell, options)
            .map_err(|e| format!("time_step: {e}"))?;
        let mut e = Experiment {
            sys,
            scene: scene.clone(),
            mean_diameter,
            stress_contact: Matrix3::zeros(),
            stress_kinetic: Matrix3::zeros(),
            fluctuation_power: 0.0,
            input_work: 0.0,
            contact_work: 0.0,
            elastic_reference: 0.0,
            kinetic_reference: 0.0,
            dissipation_reference: Dissipation::default(),
            integrated: [0.0; 6],
            rows: Vec::new(),
            warnings: Vec::new(),
            stages: Vec::new(),
            stop,
            vtk: None,
            vtk_frames: 0,
            rows_in_stage: 0,
            temperature: law_temperature(&scene.contact.normal),
            plastic: PlasticReadout::of(&scene.contact.normal),
            checkpoint: None,
        };
        e.refresh();
        Ok(e)
    }

    fn refresh(&mut self) {
        let (c, k) = self.sys.stress_parts();
        self.stress_contact = c;
        self.stress_kinetic = k;
        self.fluctuation_power = self.sys.fluctuation_power();
    }

    /// The stress the servo controls and the series reports (symmetric, contact +
    /// kinetic).
    pub fn stress(&self) -> Matrix3<f64> {
        sym(&(self.stress_contact + self.stress_kinetic))
    }

    pub fn t_c(&self) -> f64 {
        self.sys.contact_time()
    }

    /// Powers with velocity gradient `l` at the current state: input `V tr(L σ)` and
    /// contact `Σ F·v' + T·ω + Σ_c f·(L l_c)`.
    fn powers(&self, l: &Matrix3<f64>) -> (f64, f64) {
        let v = self.sys.cell().volume();
        let tr = |s: &Matrix3<f64>| (l * s).trace();
        let input = v * tr(&(self.stress_contact + self.stress_kinetic));
        let contact = self.fluctuation_power - v * tr(&self.stress_contact);
        (input, contact)
    }

    /// One step under the controls; returns the velocity gradient used.
    fn advance(&mut self, slots: &[Ctl; 6], servo: &mut Servo) -> Result<Matrix3<f64>, String> {
        if self.sys.counters().steps % 20 == 0 && slots.iter().any(|c| matches!(c, Ctl::Stress(_)))
        {
            servo.set_modulus(self.affine_modulus());
        }
        let sigma = self.stress();
        let l = servo.velocity_gradient(slots, &sigma);
        let (in0, c0) = self.powers(&l);
        self.sys.set_velocity_gradient(l);
        self.sys.step().map_err(|e| e.to_string())?;
        self.refresh();
        let (in1, c1) = self.powers(&l);
        let dt = self.sys.dt();
        self.input_work += 0.5 * (in0 + in1) * dt;
        self.contact_work += 0.5 * (c0 + c1) * dt;
        for (k, &(r, c)) in SLOTS.iter().enumerate() {
            self.integrated[k] += l[(r, c)] * dt;
        }
        Ok(l)
    }

    /// The affine modulus `k φ C / (6π r)` of the current contact network
    /// (Göncü, Durán & Luding 2010), with C at least 4 (a loose gas would give none).
    fn affine_modulus(&self) -> f64 {
        let k = self.sys.stiffness_scale();
        let phi = self.sys.volume_fraction();
        let c =
            (2.0 * self.sys.contact_count() as f64 / self.sys.particles().len() as f64).max(4.0);
        k * phi * c / (6.0 * std::f64::consts::PI * 0.5 * self.mean_diameter)
    }

    /// A servo for this state; τ is two wave-crossing times of the cell at the jammed
    /// modulus (at least 50 steps), short against any stage.
    fn servo(&self, rate_max: f64) -> Servo {
        let m0 = self.affine_modulus();
        let k = self.sys.stiffness_scale();
        let jammed = k * 0.64 * 6.0 / (6.0 * std::f64::consts::PI * 0.5 * self.mean_diameter);
        let rho = self.scene.particles.density * 0.64;
        let side = self.sys.cell().volume().cbrt();
        let wave = side / (jammed / rho).sqrt();
        let tau = (0.5 * wave).max(20.0 * self.sys.dt());
        Servo::new(m0, tau, rate_max, self.sys.dt())
    }

    fn record(&mut self, stage: usize) -> Result<(), String> {
        let snapshot = self.sys.snapshot();
        if self.rows.last().is_none_or(|r| r.stage != stage) {
            self.rows_in_stage = 0;
        }
        if let Some((dir, every)) = &self.vtk {
            if self.rows_in_stage % every == 0 {
                crate::outputs::vtk::write(
                    dir,
                    self.vtk_frames,
                    &snapshot,
                    &self.sys.particles().force,
                )?;
                self.vtk_frames += 1;
            }
        }
        self.rows_in_stage += 1;
        let tensors = Tensors::of(&snapshot);
        let network = Network::of(&snapshot, self.plastic);
        let elastic = self.sys.elastic_energy();
        let kinetic = self.sys.kinetic_energy();
        let dissipation = self.sys.dissipation() - self.dissipation_reference;
        let l = self.sys.velocity_gradient();
        let d = sym(&l).norm();
        // The scale is p where no contact pulls (then Σ|f·l|/3V is the contact part of
        // p); a cohesive sample near σ = 0 keeps its contact forces' scale instead of
        // dividing by p ≈ 0.
        let scale = tensors.p.max(network.stress_scale);
        let inertial = d * self.mean_diameter
            / (scale.max(f64::MIN_POSITIVE) / self.scene.particles.density).sqrt();
        self.rows.push(Row {
            stage,
            step: self.sys.counters().steps,
            time: self.sys.time(),
            strain: log_strain(self.sys.deformation()),
            servo_stress: self.stress(),
            kinetic_energy: kinetic,
            elastic_energy: elastic,
            dissipated_energy: -self.contact_work - (elastic - self.elastic_reference),
            input_work: self.input_work,
            dissipation,
            energy_balance_error: self.input_work
                - (kinetic - self.kinetic_reference)
                - (elastic - self.elastic_reference)
                - dissipation.total(),
            inertial_number: inertial,
            tensors,
            adhesive_fraction: network.adhesive_fraction,
            mean_plastic_overlap: network.mean_plastic_overlap.unwrap_or(f64::NAN),
            temperature: self.temperature.unwrap_or(f64::NAN),
            stress_scale: scale,
        });
        Ok(())
    }

    /// Whether Ctrl-C or SIGTERM asked the run to stop.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// The driver's part of a checkpoint.
    fn driver_state(&self) -> DriverState {
        DriverState {
            mean_diameter: self.mean_diameter,
            stress_contact: self.stress_contact,
            stress_kinetic: self.stress_kinetic,
            fluctuation_power: self.fluctuation_power,
            input_work: self.input_work,
            contact_work: self.contact_work,
            elastic_reference: self.elastic_reference,
            kinetic_reference: self.kinetic_reference,
            dissipation_reference: self.dissipation_reference,
            integrated: self.integrated,
            rows: self.rows.clone(),
            warnings: self.warnings.clone(),
            stages: self.stages.clone(),
            vtk_frames: self.vtk_frames,
            rows_in_stage: self.rows_in_stage,
            temperature: self.temperature,
        }
    }

    /// The checkpoint of this experiment standing at `at`, for a scene (or a chain of
    /// scenes) of hash `scene_hash`, to write with [`checkpoint::write`].
    pub fn checkpoint_bytes(&self, at: Position, scene_hash: u64) -> Result<Vec<u8>, String> {
        let saved = Saved {
            grainlaw_version: env!("CARGO_PKG_VERSION").to_string(),
            scene_hash,
            at,
            driver: self.driver_state(),
        };
        checkpoint::encode(&saved, &self.sys.checkpoint())
    }

    /// Writes the checkpoint of the run standing at `at` (if checkpoints are on). A
    /// failed write stops the run (the reason stays in [`Checkpointing::failed`]).
    pub fn save_checkpoint(&mut self, at: Position) -> Result<(), String> {
        let Some(c) = &self.checkpoint else {
            return Ok(());
        };
        let result = self
            .checkpoint_bytes(at, c.scene_hash)
            .and_then(|bytes| checkpoint::write(&c.path, &bytes));
        let c = self.checkpoint.as_mut().expect("checked above");
        c.last = std::time::Instant::now();
        result.map_err(|e| {
            c.failed = Some(e.clone());
            format!("writing the checkpoint failed: {e}")
        })
    }

    /// A checkpoint at `at` if the interval has passed since the last one. Called
    /// between two steps: the state is then the one the next step starts from.
    fn periodic_checkpoint(&mut self, at: impl FnOnce() -> Position) -> Result<(), String> {
        match &self.checkpoint {
            Some(c) if c.last.elapsed() >= c.every => self.save_checkpoint(at()),
            _ => Ok(()),
        }
    }

    /// Takes the state of a checkpoint written at `at`: the engine's, the driver's,
    /// and the law's coefficients as the preparation or the stages up to `at` set them
    /// (they are set again, in the same order, on the law as built).
    pub fn restore(
        &mut self,
        at: &Position,
        driver: DriverState,
        engine: &[u8],
    ) -> Result<(), String> {
        let stages = self.scene.stages.len();
        let (inside, done) = match at {
            Position::Preparation(_) => (None, 0),
            Position::Stage { index, .. } => (Some(*index), *index + 1),
            Position::Before(k) => (None, *k),
        };
        if inside.is_some_and(|k| k >= stages) || done > stages {
            return Err(format!(
                "the checkpoint stands {}, but the scene has {stages} stage(s)",
                at.describe()
            ));
        }
        self.sys.restore(engine).map_err(|e| e.to_string())?;
        if let Position::Preparation(_) = at {
            self.preparation_law()?;
        } else {
            self.sys.reset_law();
            self.temperature = law_temperature(&self.scene.contact.normal);
            for k in 0..done {
                self.stage_law(k)?;
            }
        }
        let d = driver;
        self.mean_diameter = d.mean_diameter;
        self.stress_contact = d.stress_contact;
        self.stress_kinetic = d.stress_kinetic;
        self.fluctuation_power = d.fluctuation_power;
        self.input_work = d.input_work;
        self.contact_work = d.contact_work;
        self.elastic_reference = d.elastic_reference;
        self.kinetic_reference = d.kinetic_reference;
        self.dissipation_reference = d.dissipation_reference;
        self.integrated = d.integrated;
        self.rows = d.rows;
        self.warnings = d.warnings;
        self.stages = d.stages;
        self.vtk_frames = d.vtk_frames;
        self.rows_in_stage = d.rows_in_stage;
        self.temperature = d.temperature;
        Ok(())
    }

    /// Isotropic compression to the target pressure (servo) or volume fraction (fixed
    /// rate), then relaxation to static equilibrium: kinetic/elastic energy below the
    /// criterion and p within tolerance of its target. Background damping, if set,
    /// acts only here.
    pub fn prepare(&mut self, progress: &mut ProgressFn) -> Result<(), String> {
        self.preparation_law()?;
        let rate = self.scene.preparation.rate / self.t_c();
        let st = PrepProgress {
            servo: self.servo(rate),
            holding: false,
            steps: 0,
            phi0: self.sys.volume_fraction(),
        };
        self.continue_preparation(st, progress)
    }

    /// The preparation's friction, also when a state that was tested is prepared again.
    fn preparation_law(&mut self) -> Result<(), String> {
        self.sys.reset_law();
        self.temperature = law_temperature(&self.scene.contact.normal);
        let friction = self.scene.preparation.friction;
        if friction > 0.0 || self.has_friction() {
            self.set_coefficient("tangential", "friction", friction)?;
        }
        Ok(())
    }

    /// The preparation from `st` on: from its start ([`Experiment::prepare`]) or from
    /// a checkpoint's state.
    pub fn continue_preparation(
        &mut self,
        mut st: PrepProgress,
        progress: &mut ProgressFn,
    ) -> Result<(), String> {
        let prep = self.scene.preparation.clone();
        let t_c = self.t_c();
        let rate = prep.rate / t_c;
        let damping = (-prep.background_damping / t_c * self.sys.dt()).exp();
        let max_steps = (prep.max_time * t_c / self.sys.dt()) as u64;
        // Compress (servo to p, or fixed rate to φ), then hold the volume and relax;
        // back to compressing if relaxing moved p out of tolerance.
        let mut end = EQUILIBRIUM.to_string();
        loop {
            let slots = match (prep.pressure, st.holding) {
                (_, true) => [Ctl::Rate(0.0); 6],
                (Some(p), false) => {
                    // Slow down near the target: jamming stiffens the packing abruptly.
                    let e = (mean_stress(&self.stress()) - p).abs() / p;
                    st.servo.rate_max = rate * e.clamp(0.02, 1.0);
                    let c = Ctl::Stress(-p);
                    [c, c, c, Ctl::Rate(0.0), Ctl::Rate(0.0), Ctl::Rate(0.0)]
                }
                (None, false) => {
                    let c = Ctl::Rate(-rate);
                    [c, c, c, Ctl::Rate(0.0), Ctl::Rate(0.0), Ctl::Rate(0.0)]
                }
            };
            self.advance(&slots, &mut st.servo)?;
            self.damp(damping);
            st.steps += 1;
            if st.steps % 100 == 0 {
                let phi = self.sys.volume_fraction();
                let p = mean_stress(&self.stress());
                let elastic = self.sys.elastic_energy();
                let ratio = if elastic > 0.0 {
                    self.sys.kinetic_energy() / elastic
                } else {
                    f64::INFINITY
                };
                let fraction = match (prep.pressure, prep.volume_fraction) {
                    (Some(target), _) => (p / target).clamp(0.0, 1.0),
                    (_, Some(target)) => ((phi - st.phi0) / (target - st.phi0)).clamp(0.0, 1.0),
                    _ => 0.0,
                };
                progress("preparation", Some(fraction), phi);
                let on_target = match (prep.pressure, prep.volume_fraction) {
                    (Some(target), _) => (p - target).abs() <= prep.pressure_tolerance * target,
                    (_, Some(target)) => phi >= target,
                    _ => true,
                };
                // Far off target while holding (the packing relaxed away from it):
                // compress again rather than wait for an equilibrium that is not the
                // wanted one.
                let far = match prep.pressure {
                    Some(target) => (p - target).abs() > 5.0 * prep.pressure_tolerance * target,
                    None => false,
                };
                if !st.holding && on_target {
                    st.holding = true;
                } else if st.holding && (far || ratio < prep.kinetic_ratio) {
                    if on_target {
                        break;
                    }
                    st.holding = false;
                }
                let steps = st.steps;
                if steps >= max_steps || self.stopped() {
                    if steps < max_steps {
                        // Interrupted: the state after this whole step, to resume from.
                        self.save_checkpoint(Position::Preparation(st.clone()))?;
                    }
                    let state = format!("p = {p:.4e}, kinetic/elastic = {ratio:.2e}, φ = {phi:.4}");
                    let why = self.unconverged_reason(steps, max_steps, p, phi);
                    self.warnings.push(format!(
                        "preparation stopped after {steps} steps without static equilibrium: \
                         {why} ({state})"
                    ));
                    end = format!("{why} ({state})");
                    break;
                }
            }
            self.periodic_checkpoint(|| Position::Preparation(st.clone()))?;
        }
        let steps = st.steps;
        // The tests start from the law as the scene built it.
        self.sys.reset_law();
        self.temperature = law_temperature(&self.scene.contact.normal);
        // The tests' energy bookkeeping starts here.
        self.input_work = 0.0;
        self.contact_work = 0.0;
        self.elastic_reference = self.sys.elastic_energy();
        self.kinetic_reference = self.sys.kinetic_energy();
        self.dissipation_reference = self.sys.dissipation();
        self.record(0)?;
        self.stages.push(StageReport {
            name: "preparation".into(),
            steps,
            end,
            max_inertial_number: 0.0,
            stress_tracking_error: BTreeMap::new(),
            after: self.rows.last().map(After::of),
            tensile_strength: None,
            strain_at_peak: None,
            strain_at_failure: None,
        });
        Ok(())
    }

    /// Why a preparation ended short of static equilibrium: interrupted, not jammed
    /// (p or φ still short of its target at the step cap), or the step cap with the
    /// packing on target but not at rest.
    fn unconverged_reason(&self, steps: u64, max_steps: u64, p: f64, phi: f64) -> String {
        let prep = &self.scene.preparation;
        if self.stopped() && steps < max_steps {
            return "interrupted".into();
        }
        let cap = format!(
            "step cap ({max_steps} steps = preparation.max_time {:e} t_c)",
            prep.max_time
        );
        match (prep.pressure, prep.volume_fraction) {
            (Some(target), _) if p < (1.0 - prep.pressure_tolerance) * target => {
                format!("not jammed (p below target {target:e}) at the {cap}")
            }
            (_, Some(target)) if phi < target => {
                format!("not jammed (φ below target {target}) at the {cap}")
            }
            _ => format!("{cap}, not at rest"),
        }
    }

    /// Whether the law has sliding friction to set.
    fn has_friction(&self) -> bool {
        self.sys
            .coefficients()
            .iter()
            .any(|(n, _)| n == "tangential.friction")
    }

    /// Change one coefficient of the running law (validated with the scene already).
    fn set_coefficient(&mut self, slot: &str, name: &str, value: f64) -> Result<(), String> {
        self.sys
            .set_coefficient(slot, name, value)
            .map_err(|e| e.to_string())
    }

    /// Background damping: scales the fluctuation and angular velocities by `factor`.
    fn damp(&mut self, factor: f64) {
        if factor < 1.0 {
            let (v, w) = self.sys.velocities_mut();
            for v in v.iter_mut() {
                *v *= factor;
            }
            for w in w.iter_mut() {
                *w *= factor;
            }
        }
    }

    /// `steps` steps under the prescribed velocity gradient `l` (its upper triangle).
    pub fn strain(&mut self, l: &Matrix3<f64>, steps: u64) -> Result<(), String> {
        let slots = SLOTS.map(|rc| Ctl::Rate(l[rc]));
        let mut servo = self.servo(0.0);
        for _ in 0..steps {
            self.advance(&slots, &mut servo)?;
        }
        Ok(())
    }

    /// Holds the cell and relaxes, with background damping at `rate` (1/time), until
    /// kinetic/elastic energy falls below `kinetic_ratio` (checked every 50 steps) or
    /// `max_steps` pass; returns whether the criterion was met.
    pub fn relax(&mut self, kinetic_ratio: f64, rate: f64, max_steps: u64) -> Result<bool, String> {
        let factor = (-rate * self.sys.dt()).exp();
        let mut servo = self.servo(0.0);
        let slots = [Ctl::Rate(0.0); 6];
        for step in 1..=max_steps {
            self.advance(&slots, &mut servo)?;
            self.damp(factor);
            if step % 50 == 0
                && self.sys.kinetic_energy() < kinetic_ratio * self.sys.elastic_energy()
            {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// The packing now, for saving and reuse.
    pub fn packing(&self) -> Packing {
        Packing {
            particles: self.sys.particles().clone(),
            cell: self.sys.cell().clone(),
        }
    }

    /// The name a stage's report and messages carry.
    pub fn stage_label(&self, index: usize) -> String {
        let stage = &self.scene.stages[index];
        if stage.name.is_empty() {
            format!("stage {} ({:?})", index + 1, stage.path)
        } else {
            stage.name.clone()
        }
    }

    pub fn run_stage(&mut self, index: usize, progress: &mut ProgressFn) -> Result<(), String> {
        self.stage_law(index)?;
        let stage = &self.scene.stages[index];
        let t_c = self.t_c();
        let rate = stage.rate / t_c;
        let control = stage_control(stage, rate, &self.stress(), t_c);
        let servo = self.servo(5.0 * rate);
        self.integrated = [0.0; 6];
        let st = StageProgress {
            slots: control.slots,
            control,
            servo,
            start_time: self.sys.time(),
            steps: 0,
            sign: 1.0,
            reversals: 0,
            max_inertial: 0.0,
            tracking: [0.0; 6],
            // The same while the sample has not softened (σ_1 within 90 % of its
            // peak, or never tensile): a miss only after the peak is a failure the
            // servo cannot follow, not a rate it cannot hold.
            tracking_intact: [0.0; 6],
            intact_rows: 0,
            // The largest principal stress of the stage and the driving strain there;
            // the peak of the until condition's quantity; where a relative condition
            // held.
            peak_tension: (f64::NEG_INFINITY, 0.0),
            until_peak: f64::NEG_INFINITY,
            strain_at_failure: None,
            settled_at: None,
            transit: false,
        };
        self.continue_stage(index, st, progress)
    }

    /// The coefficients stage `index` sets, on the law as the stages before it left it.
    fn stage_law(&mut self, index: usize) -> Result<(), String> {
        let stage = &self.scene.stages[index];
        let friction = stage.friction;
        let contact = stage.contact.clone();
        if let Some(mu) = friction {
            self.set_coefficient("tangential", "friction", mu)?;
        }
        for (slot, values) in &contact {
            // `friction` sets μ_s and μ_d together: it goes first, so that a
            // `dynamic_friction` beside it is not undone.
            let mut values: Vec<_> = values.iter().collect();
            values.sort_by_key(|(name, _)| *name != "friction");
            for (name, &value) in values {
                self.set_coefficient(slot, name, value)?;
                if slot == "normal" && name == "temperature" {
                    self.temperature = Some(value);
                }
            }
        }
        Ok(())
    }

    /// Stage `index` from `st` on: from its start ([`Experiment::run_stage`]) or from
    /// a checkpoint's state.
    pub fn continue_stage(
        &mut self,
        index: usize,
        mut st: StageProgress,
        progress: &mut ProgressFn,
    ) -> Result<(), String> {
        let stage: Stage = self.scene.stages[index].clone();
        let label = self.stage_label(index);
        let t_c = self.t_c();
        let dt = self.sys.dt();
        let until = stage.until.as_deref().map(Condition::parse).transpose()?;
        let control = st.control.clone();
        let drive_rate = control.drive.map(|k| match control.slots[k] {
            Ctl::Rate(r) => r.abs(),
            Ctl::Stress(_) => 0.0,
        });
        let legs = if stage.cycles > 0 {
            4.0 * stage.cycles as f64
        } else {
            1.0
        };
        let expected = match (stage.strain, drive_rate, stage.time) {
            (Some(e), Some(r), _) if r > 0.0 => Some(legs * e / (r * dt)),
            (_, _, Some(t)) => Some(t / dt),
            _ => None,
        };
        let every = expected.map_or(1000, |n| {
            ((n / self.scene.output.rows_per_stage as f64) as u64).max(1)
        });
        let max_steps = expected.map_or((1e6 * t_c / dt) as u64, |n| (2.0 * n) as u64 + 1000);
        let named_failure = stage.until.as_deref().map(str::trim) == Some("failure");
        let end = loop {
            self.advance(&st.slots, &mut st.servo)?;
            st.steps += 1;
            let steps = st.steps;
            st.transit |= st.settled_at.is_none() && st.servo.clamped;
            let drive_strain = control.drive.map_or(0.0, |k| self.integrated[k]);
            let mut end = None;
            if let (Some(a), Some(_)) = (stage.strain, control.drive) {
                if stage.cycles == 0 {
                    if drive_strain.abs() >= a {
                        end = Some("strain");
                    }
                } else {
                    let s0 = match control.slots[control.drive.unwrap()] {
                        Ctl::Rate(r) => r.signum(),
                        Ctl::Stress(_) => 1.0,
                    };
                    let e = drive_strain * s0;
                    if st.sign > 0.0 && e >= a || st.sign < 0.0 && e <= -a {
                        st.sign = -st.sign;
                        st.reversals += 1;
                        for s in st.slots.iter_mut() {
                            if let Ctl::Rate(r) = s {
                                *r = -*r;
                            }
                        }
                    }
                    if st.reversals == 2 * stage.cycles && st.sign > 0.0 && e >= 0.0 {
                        end = Some("cycles");
                    }
                }
            }
            if let Some(t) = stage.time {
                if self.sys.time() - st.start_time >= t {
                    end = Some("time");
                }
            }
            if steps % 20 == 0 {
                let s = self.stress();
                let sigma_1 = largest_principal(&s);
                if sigma_1 > st.peak_tension.0 {
                    st.peak_tension = (sigma_1, drive_strain);
                }
                if let Some(c) = &until {
                    // Counting contacts is a pass over the pairs: only when asked for.
                    let coordination = if c.quantity == "coordination" {
                        2.0 * self.sys.contact_count() as f64 / self.sys.particles().len() as f64
                    } else {
                        f64::NAN
                    };
                    let x = c.value(&Observed {
                        stress: s,
                        phi: self.sys.volume_fraction(),
                        coordination,
                    });
                    st.until_peak = st.until_peak.max(x);
                    if c.holds(x, st.until_peak) {
                        end = Some(if named_failure { "failure" } else { "until" });
                        if c.is_relative() {
                            st.strain_at_failure = Some(drive_strain);
                        }
                    }
                }
            }
            if end.is_none() && steps >= max_steps {
                return Err(format!(
                    "{label}: no end after {steps} steps (strain {drive_strain:.4e}); \
                     check the stage's strain, time and until"
                ));
            }
            if steps % every == 0 || end.is_some() {
                self.record(index + 1)?;
                let i = self.rows.last().map_or(0.0, |r| r.inertial_number);
                st.max_inertial = st.max_inertial.max(i);
                // After the servo's start-up: the first tenth of the stage and, for a
                // target far from the stage's start (unloading to σ = 0: the servo ran
                // at its largest rate), 25 τ after its arrival (the first row where no
                // slot runs at its largest rate; the slow mode of the servo decays as
                // exp(−0.21 t/τ), so 25 τ take an overshoot of the proportional band
                // down 200-fold). A servo still on its way at the stage's end is
                // measured there. Relative to the row's stress scale, p for a
                // cohesionless packing: a target of 0 is measured against the contact
                // forces' scale, not against p ≈ 0.
                let now = self.sys.time();
                if st.settled_at.is_none() && !st.servo.clamped {
                    st.settled_at = Some(now + if st.transit { 25.0 * st.servo.tau } else { 0.0 });
                }
                let started = expected.is_none_or(|n| steps as f64 >= 0.1 * n);
                if started && (st.settled_at.is_some_and(|t| now >= t) || end.is_some()) {
                    let sigma = self.stress();
                    let scale = self.rows.last().map_or(0.0, |r| r.stress_scale);
                    let intact = st.peak_tension.0 <= 0.0
                        || largest_principal(&sigma) >= 0.9 * st.peak_tension.0;
                    for (k, slot) in st.slots.iter().enumerate() {
                        if let Ctl::Stress(target) = *slot {
                            let miss = (sigma[SLOTS[k]] - target).abs() / target.abs().max(scale);
                            st.tracking[k] = st.tracking[k].max(miss);
                            if intact {
                                st.tracking_intact[k] = st.tracking_intact[k].max(miss);
                            }
                        }
                    }
                    st.intact_rows += u64::from(intact);
                }
                let fraction = expected.map(|n| (steps as f64 / n).min(1.0));
                progress(&label, fraction, drive_strain);
            }
            if let Some(e) = end {
                break e;
            }
            if self.stopped() {
                // Ctrl-C or SIGTERM: the state after this whole step is the one to
                // resume from; then the interrupted state's row (unless this step's
                // row was just recorded) for the outputs kept.
                self.save_checkpoint(Position::Stage {
                    index,
                    progress: Box::new(st.clone()),
                })?;
                if steps % every != 0 {
                    self.record(index + 1)?;
                    let i = self.rows.last().map_or(0.0, |r| r.inertial_number);
                    st.max_inertial = st.max_inertial.max(i);
                }
                break "interrupted";
            }
            self.periodic_checkpoint(|| Position::Stage {
                index,
                progress: Box::new(st.clone()),
            })?;
        };
        let StageProgress {
            slots,
            max_inertial,
            tracking,
            tracking_intact,
            intact_rows,
            peak_tension,
            strain_at_failure,
            steps,
            ..
        } = st;
        if max_inertial > QUASI_STATIC_INERTIAL_NUMBER {
            self.warnings.push(format!(
                "{label}: inertial number up to {max_inertial:.2e} > {QUASI_STATIC_INERTIAL_NUMBER:e}: \
                 not quasi-static (lower the stage's rate)"
            ));
        }
        let held = |errors: [f64; 6]| -> BTreeMap<String, f64> {
            slots
                .iter()
                .zip(COMPONENTS)
                .zip(errors)
                .filter(|((slot, _), _)| matches!(slot, Ctl::Stress(_)))
                .map(|((_, name), e)| (name.to_string(), e))
                .collect()
        };
        let stress_tracking_error = held(tracking);
        let before_peak = held(tracking_intact);
        for (name, e) in &stress_tracking_error {
            let intact = before_peak[name];
            if *e > STRESS_TRACKING_TOLERANCE && intact <= STRESS_TRACKING_TOLERANCE {
                self.warnings.push(format!(
                    "{label}: stress_{name} missed its target by up to {:.1} % (> {:.0} %) \
                     only after the peak of the largest principal stress ({:.4e}), {}: \
                     the sample failed faster than the servo follows (a lower rate does \
                     not remove this)",
                    100.0 * e,
                    100.0 * STRESS_TRACKING_TOLERANCE,
                    peak_tension.0,
                    if intact_rows > 0 {
                        format!("within {:.2} % before it", 100.0 * intact)
                    } else {
                        "reached before the servo's start-up ended".to_string()
                    }
                ));
            } else if *e > STRESS_TRACKING_TOLERANCE {
                self.warnings.push(format!(
                    "{label}: stress_{name} missed its target by up to {:.1} % (> {:.0} %): \
                     the servo cannot hold it at this rate (lower the stage's rate)",
                    100.0 * e,
                    100.0 * STRESS_TRACKING_TOLERANCE
                ));
            }
        }
        self.stages.push(StageReport {
            name: label,
            steps,
            end: end.to_string(),
            max_inertial_number: max_inertial,
            stress_tracking_error,
            after: self.rows.last().map(After::of),
            tensile_strength: peak_tension.0.is_finite().then_some(peak_tension.0),
            strain_at_peak: peak_tension.0.is_finite().then_some(peak_tension.1),
            strain_at_failure,
        });
        Ok(())
    }
}
