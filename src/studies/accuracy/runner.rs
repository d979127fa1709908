//! Running an accuracy file: one preparation per system size and seed (at the default
//! time step), then every setting at every seed from its prepared packing, and the
//! binary collisions of every time step, one task per core.
//!
//! Each task runs on a one-thread pool of its own, so that its cost is one core's:
//! wall time, and the CPU time of that thread (`/proc/thread-self/schedstat`, else
//! `/proc/thread-self/stat`; the wall time where neither exists). Tasks start longest
//! first, so that the last to finish is a short one.

use super::file::{rate, AccuracyFile, Setting};
use crate::driver::experiment::{Experiment, Row};
use grainlaw_rve::collision::{collide, CollisionSpec};
use grainlaw_rve::{Options, TimeStepPolicy};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Steps each run holds its prepared packing at the setting's time step before the
/// compression.
const SETTLE_STEPS: f64 = 200.0;

/// What one piece of work cost.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cost {
    pub particle_steps: f64,
    pub wall_s: f64,
    pub core_s: f64,
}

impl std::ops::Add for Cost {
    type Output = Cost;
    fn add(self, o: Cost) -> Cost {
        Cost {
            particle_steps: self.particle_steps + o.particle_steps,
            wall_s: self.wall_s + o.wall_s,
            core_s: self.core_s + o.core_s,
        }
    }
}

/// The CPU time of the calling thread in seconds, if the system says.
fn thread_cpu() -> Option<f64> {
    if let Ok(s) = std::fs::read_to_string("/proc/thread-self/schedstat") {
        if let Some(ns) = s
            .split_whitespace()
            .next()
            .and_then(|x| x.parse::<f64>().ok())
        {
            return Some(ns * 1e-9);
        }
    }
    let s = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // After the command name in parentheses: fields 3 … ; utime and stime are 14, 15,
    // in clock ticks of USER_HZ = 100 (fixed in the Linux ABI).
    let rest = &s[s.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Measures `f`'s wall and CPU time on this thread.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    let (t0, c0) = (Instant::now(), thread_cpu());
    let out = f();
    let wall = t0.elapsed().as_secs_f64();
    let core = match (c0, thread_cpu()) {
        (Some(a), Some(b)) => b - a,
        _ => wall,
    };
    (out, wall, core)
}

/// A prepared packing of one size and seed.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub particles: usize,
    pub seed: usize,
    pub file: PathBuf,
    pub cost: Cost,
}

/// One setting at one seed.
#[derive(Clone)]
pub struct Run {
    pub setting: Setting,
    pub seed: usize,
    /// The prepared row first, then the compression's; empty if it failed.
    pub rows: Vec<Row>,
    /// The compression's cost (not the re-relaxation at the setting's time step).
    pub cost: Cost,
    /// The largest inertial number the compression reached.
    pub max_inertial_number: f64,
    /// Why the run failed (a time step too large for the packing, …).
    pub failed: Option<String>,
    /// The driver's warnings of the compression (not quasi-static, the servo missing
    /// the lateral stress).
    pub warnings: Vec<String>,
}

/// One collision of the time-step knob.
#[derive(Clone, Debug)]
pub struct Collision {
    pub steps_per_contact: f64,
    pub phase: f64,
    pub restitution: f64,
    pub duration: f64,
    pub cost: Cost,
}

/// What an accuracy run produced.
pub struct Outcome {
    pub preparations: Vec<Prepared>,
    pub runs: Vec<Run>,
    pub collisions: Vec<Collision>,
    pub warnings: Vec<String>,
}

/// Runs `work` over `items` on `threads` threads, each task on a one-thread rayon pool
/// of its own, longest first by `cost`; results in the order of `items`.
fn parallel<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    cost: impl Fn(&T) -> f64,
    work: impl Fn(&T) -> R + Sync,
    bar: &ProgressBar,
) -> Result<Vec<R>, String> {
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by(|&a, &b| cost(&items[b]).total_cmp(&cost(&items[a])));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    let threads = threads.clamp(1, items.len().max(1));
    std::thread::scope(|scope| -> Result<(), String> {
        let mut handles = Vec::new();
        for _ in 0..threads {
            handles.push(scope.spawn(|| -> Result<(), String> {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .map_err(|e| e.to_string())?;
                pool.install(|| loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&i) = order.get(k) else {
                        return Ok(());
                    };
                    let r = work(&items[i]);
                    bar.inc(1);
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(r);
                    }
                })
            }));
        }
        for h in handles {
            h.join()
                .map_err(|_| "a worker thread panicked".to_string())??;
        }
        Ok(())
    })?;
    let all = results.into_inner().map_err(|e| e.to_string())?;
    all.into_iter()
        .enumerate()
        .map(|(i, r)| r.ok_or(format!("task {i} did not run")))
        .collect()
}

/// Why an accuracy run ended without results.
#[derive(Debug)]
pub enum RunError {
    /// A preparation ended short of static equilibrium.
    Unprepared(String),
    /// A preparation failed, the run was interrupted, or the outputs could not be kept.
    Failed(String),
}

fn prepare(file: &AccuracyFile, n: usize, seed: usize, dir: &Path) -> Result<Prepared, RunError> {
    let scene = file.preparation_scene(n, seed);
    let what = format!("preparation of {n} particles, seed {}", file.seed(seed));
    let failed = |e: String| RunError::Failed(format!("{what}: {e}"));
    let stop = crate::cli::run::stop_flag();
    let (exp, wall, core) = timed(|| -> Result<Experiment, RunError> {
        let mut exp = Experiment::new(&scene, stop).map_err(failed)?;
        exp.prepare(&mut |_, _, _| {}).map_err(failed)?;
        Ok(exp)
    });
    let exp = exp?;
    if exp.stopped() {
        return Err(RunError::Failed("interrupted".into()));
    }
    let report = &exp.stages[exp.stages.len() - 1];
    if !report.is_equilibrium() && !scene.preparation.allow_unconverged {
        return Err(RunError::Unprepared(format!(
            "{what}: the preparation did not reach static equilibrium: {}; nothing was \
             measured (raise preparation.max_time, or set preparation.allow_unconverged \
             = true)",
            report.end
        )));
    }
    let path = dir.join(format!("N{n}_seed{}.data", file.seed(seed)));
    let text = exp.packing().to_lammps_data();
    crate::outputs::atomically(&path, |tmp| {
        std::fs::write(tmp, &text).map_err(|e| e.to_string())
    })
    .map_err(failed)?;
    Ok(Prepared {
        particles: n,
        seed,
        file: path,
        cost: Cost {
            particle_steps: (n as u64 * report.steps) as f64,
            wall_s: wall,
            core_s: core,
        },
    })
}

/// One setting at one seed from its prepared packing: the packing in an engine with
/// the setting's time step and skin, held at its pressure for [`SETTLE_STEPS`] steps
/// at that time step, then compressed.
fn run(file: &AccuracyFile, s: &Setting, seed: usize, packing: &Path) -> Run {
    let mut out = Run {
        setting: *s,
        seed,
        rows: Vec::new(),
        cost: Cost::default(),
        max_inertial_number: f64::NAN,
        failed: None,
        warnings: Vec::new(),
    };
    match run_inner(file, s, seed, packing, &mut out) {
        Ok(()) => {}
        Err(e) => out.failed = Some(e),
    }
    out
}

fn run_inner(
    file: &AccuracyFile,
    s: &Setting,
    seed: usize,
    packing: &Path,
    out: &mut Run,
) -> Result<(), String> {
    let p0 = file.base.preparation.pressure.unwrap_or(f64::NAN);
    let mut scene = file.scene(s, seed, Some(packing), 1e-5);
    // The packing is at rest already: 200 steps of the preparation at this time step
    // (its servo holding p), not a second relaxation to the criterion, which costs as
    // much as the first one in a large system (the kinetic energy the servo keeps up
    // hovers near it).
    scene.preparation.max_time = SETTLE_STEPS / s.steps_per_contact;
    let mut exp = Experiment::new(&scene, crate::cli::run::stop_flag())?;
    // The same packing in an engine with the setting's skin. The driver's state (mean
    // diameter, stress) was computed from this very packing, and the forces do not
    // depend on the skin, so it holds for the new engine too.
    let options = Options {
        time_step: TimeStepPolicy {
            dt: None,
            steps_per_contact: s.steps_per_contact,
            allow_large_dt: false,
            ..TimeStepPolicy::default()
        },
        skin_fraction: s.skin,
        ..Options::default()
    };
    let pack = exp.packing();
    let n = pack.particles.len();
    let d_mean = 2.0 * pack.particles.radius.iter().sum::<f64>() / n as f64;
    exp.sys = scene
        .law()?
        .system(pack.particles, pack.cell, options)
        .map_err(|e| format!("time_step: {e}"))?;
    exp.prepare(&mut |_, _, _| {})?;
    let p = exp.rows.last().map_or(f64::NAN, |r| r.tensors.p);
    // Three times the preparation's tolerance: the check refuses a packing that does
    // not hold its pressure at this time step, beyond the servo's own fluctuation,
    // which for a small packing reloaded is of the preparation's tolerance itself
    // (N = 50: p = 97.9–101.05 after the 200 steps, prepared within 1 % of 100).
    let tolerance = 3.0 * scene.preparation.pressure_tolerance;
    // NaN (no row) is off target too.
    if (p - p0).abs().is_nan() || (p - p0).abs() > tolerance * p0 {
        return Err(format!(
            "the prepared packing drifted off its pressure at this time step: p = {p:.4e} \
             after {SETTLE_STEPS} steps (target {p0:e} within {tolerance:e}, three times \
             preparation.pressure_tolerance)"
        ));
    }
    let rate = rate(
        s.inertial_number,
        exp.t_c(),
        d_mean,
        scene.particles.density,
        p0,
    );
    if !(rate > 0.0 && rate <= 0.1) {
        return Err(format!(
            "inertial_number = {} needs a strain rate of {rate:.3e}/t_c (valid: <= 0.1)",
            s.inertial_number
        ));
    }
    scene.stages[0].rate = rate;
    exp.scene = scene;
    let before = exp.warnings.len();
    let (r, wall, core) = timed(|| exp.run_stage(0, &mut |_, _, _| {}));
    r?;
    if exp.stopped() {
        return Err("interrupted".into());
    }
    let report = &exp.stages[exp.stages.len() - 1];
    out.cost = Cost {
        particle_steps: (n as u64 * report.steps) as f64,
        wall_s: wall,
        core_s: core,
    };
    out.max_inertial_number = report.max_inertial_number;
    out.rows = std::mem::take(&mut exp.rows);
    out.warnings = exp.warnings[before..].to_vec();
    Ok(())
}

/// A head-on collision of two mean spheres with the scene's law.
fn collision(file: &AccuracyFile, n: f64, phase: f64) -> Result<Collision, String> {
    let p = &file.base.particles;
    let law = file.base.law()?;
    let spec = CollisionSpec {
        radius: p.radius,
        density: p.density,
        normal_speed: file.collision.speed,
        tangential_speed: 0.0,
        dt_fraction: n,
        onset_phase: phase,
    };
    let (m, wall, core) = timed(|| collide(&*law, &spec));
    let m = m.map_err(|e| e.to_string())?;
    Ok(Collision {
        steps_per_contact: n,
        phase,
        restitution: m.restitution,
        duration: m.contact_duration,
        cost: Cost {
            particle_steps: 2.0 * m.steps_in_contact as f64,
            wall_s: wall,
            core_s: core,
        },
    })
}

enum Task {
    Run(Setting, usize),
    Collision(f64, f64),
}

fn bar(quiet: bool, len: usize, what: &str) -> Result<ProgressBar, String> {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(len as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "accuracy [{{bar:30}}] {{pos}}/{{len}} {what}  ETA {{eta}}"
        ))
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    Ok(bar)
}

/// Prepares every size and seed (packings into `packings`), then runs every setting
/// at every seed and the collision set; `threads` tasks at a time (0: all cores;
/// default the base scene's `threads`).
pub fn run_accuracy(
    file: &AccuracyFile,
    threads: Option<usize>,
    quiet: bool,
    packings: &Path,
) -> Result<Outcome, RunError> {
    let failed = RunError::Failed;
    std::fs::create_dir_all(packings)
        .map_err(|e| failed(format!("{}: {e}", packings.display())))?;
    let threads = match threads.unwrap_or(file.base.threads) {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    let stop = crate::cli::run::stop_flag();
    let jobs: Vec<(usize, usize)> = file
        .sizes()
        .into_iter()
        .flat_map(|n| (0..file.seeds).map(move |k| (n, k)))
        .collect();
    let b = bar(quiet, jobs.len(), "preparations").map_err(failed)?;
    let prepared = parallel(
        &jobs,
        threads,
        |&(n, _)| n as f64,
        |&(n, k)| prepare(file, n, k, packings),
        &b,
    )
    .map_err(failed)?;
    b.finish_and_clear();
    if stop.load(Ordering::Relaxed) {
        return Err(failed("interrupted: nothing written".into()));
    }
    let mut preparations = Vec::new();
    let mut first_failure = None;
    for p in prepared {
        match p {
            Ok(p) => preparations.push(p),
            // An unconverged preparation is reported before a failure it may explain.
            Err(RunError::Unprepared(m)) => return Err(RunError::Unprepared(m)),
            Err(e) => {
                first_failure.get_or_insert(e);
            }
        }
    }
    if let Some(e) = first_failure {
        return Err(e);
    }
    let packing = |n: usize, k: usize| -> PathBuf {
        preparations
            .iter()
            .find(|p| p.particles == n && p.seed == k)
            .map(|p| p.file.clone())
            .unwrap_or_default()
    };
    let mut tasks: Vec<Task> = Vec::new();
    for s in file.settings() {
        for k in 0..file.seeds {
            tasks.push(Task::Run(s, k));
        }
    }
    let phases = file.collision.phases;
    for &n in &file.values[0] {
        for j in 0..phases {
            tasks.push(Task::Collision(n, j as f64 / phases as f64));
        }
    }
    enum Done {
        Run(Box<Run>),
        Collision(Result<Collision, String>),
    }
    let b = bar(quiet, tasks.len(), "runs (settings × seeds, collisions)").map_err(failed)?;
    let done = parallel(
        &tasks,
        threads,
        |t| match t {
            Task::Run(s, _) => s.cost(),
            Task::Collision(..) => 0.0,
        },
        |t| match t {
            Task::Run(s, k) => Done::Run(Box::new(run(file, s, *k, &packing(s.particles, *k)))),
            Task::Collision(n, ph) => Done::Collision(collision(file, *n, *ph)),
        },
        &b,
    )
    .map_err(failed)?;
    b.finish_and_clear();
    if stop.load(Ordering::Relaxed) {
        return Err(failed("interrupted: nothing written".into()));
    }
    let mut runs = Vec::new();
    let mut collisions = Vec::new();
    let mut warnings = Vec::new();
    let mut warned: Vec<(String, usize, String)> = Vec::new();
    for d in done {
        match d {
            Done::Run(r) => {
                if let Some(why) = &r.failed {
                    warnings.push(format!(
                        "setting {}, seed {}: failed: {why}",
                        r.setting.label(),
                        file.seed(r.seed)
                    ));
                }
                // One line per setting: the first seed's warning and how many warned.
                if let Some(w) = r.warnings.first() {
                    let label = r.setting.label();
                    match warned.iter_mut().find(|(l, _, _)| *l == label) {
                        Some(entry) => entry.1 += 1,
                        None => warned.push((label, 1, w.clone())),
                    }
                }
                runs.push(*r);
            }
            Done::Collision(c) => collisions.push(c.map_err(|e| {
                failed(format!(
                    "collision with {}: {e}",
                    file.base.contact.normal.model()
                ))
            })?),
        }
    }
    for (label, seeds, first) in warned {
        warnings.push(format!(
            "setting {label}: {seeds} of {} seeds warned, e.g.: {first}",
            file.seeds
        ));
    }
    Ok(Outcome {
        preparations,
        runs,
        collisions,
        warnings,
    })
}
