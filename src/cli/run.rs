//! `grainlaw run SCENE.toml --out DIR`: an element test from a scene file, with a
//! progress bar, writing the series (CSV, Parquet, NetCDF), a summary, VTK files and a
//! plot. Ctrl-C ends the current stage at the next step and writes what was reached.
//! A checkpoint (`checkpoint.bin`) is written at the end of every stage, every
//! `--checkpoint-minutes` inside one, and at Ctrl-C/SIGTERM; `--resume` continues
//! from it, bit for bit, a run that was interrupted or killed (SIGKILL included).

use super::failure::{Failure, Kind, OrFail};
use super::outdir::OutDir;
use crate::driver::checkpoint::{self, Checkpointing, Position};
use crate::driver::experiment::{Experiment, PrepProgress, ProgressFn, Row, StageReport};
use crate::outputs::{atomically, plot, series};
use crate::scene::Scene;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The scene (TOML; README, "Scenes").
    pub scene: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Threads (default: the scene's `threads`, 0 = all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Continue the run in --out from its checkpoint (`checkpoint.bin`), after Ctrl-C,
    /// SIGTERM, SIGKILL or a crash: the outputs are those of the run uninterrupted.
    #[arg(long)]
    pub resume: bool,
    /// Wall-time minutes between two checkpoints inside a stage (also written at the
    /// end of every stage and at Ctrl-C/SIGTERM).
    #[arg(long, default_value_t = Checkpoints::default().minutes)]
    pub checkpoint_minutes: f64,
}

/// How a run checkpoints, and whether it resumes from the checkpoint in `--out`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkpoints {
    /// Wall-time minutes between two checkpoints inside a stage.
    pub minutes: f64,
    pub resume: bool,
}

impl Default for Checkpoints {
    fn default() -> Self {
        Checkpoints {
            minutes: 10.0,
            resume: false,
        }
    }
}

#[derive(Serialize)]
struct Summary<'a> {
    grainlaw_version: &'static str,
    scene: &'a Scene,
    particles: usize,
    dt: f64,
    contact_time: f64,
    steps: u64,
    wall_time: f64,
    particle_steps_per_second: f64,
    threads: usize,
    interrupted: bool,
    stages: &'a [StageReport],
    warnings: &'a [String],
}

/// The stop flag, set by Ctrl-C and SIGTERM (what `timeout`, Slurm and `kill` send;
/// one handler per process).
pub fn stop_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        // Without a handler (e.g. another one is installed) a signal just kills.
        let _ = ctrlc::set_handler(move || f.store(true, std::sync::atomic::Ordering::Relaxed));
        flag
    })
    .clone()
}

pub fn run(args: &RunArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&args.scene)
        .map_err(|e| Failure::bad_input(format!("{}: {e}", args.scene.display())))?;
    let scene = Scene::from_toml(&text)
        .map_err(|e| Failure::bad_input(format!("{}: {e}", args.scene.display())))?;
    let checkpoints = Checkpoints {
        minutes: args.checkpoint_minutes,
        resume: args.resume,
    };
    let outcome = run_scene_with(&scene, &args.out, args.quiet, args.threads, checkpoints)
        .map_err(|e| e.context(args.scene.display()))?;
    eprintln!(
        "grainlaw run: {} particles, {} steps, {} rows → {}{}",
        outcome.particles,
        outcome.steps,
        outcome.rows.len(),
        args.out.display(),
        if outcome.interrupted {
            " (interrupted)"
        } else {
            ""
        }
    );
    if outcome.interrupted {
        return Err(interrupted(&args.scene, &args.out));
    }
    Ok(())
}

fn interrupted(scene: &Path, out: &Path) -> Failure {
    Failure::new(
        Kind::Interrupted,
        format!(
            "interrupted (Ctrl-C or SIGTERM); the outputs reached so far are in {} \
             (\"interrupted\": true in summary.json); continue with: grainlaw run {} \
             --out {} --resume",
            out.display(),
            scene.display(),
            out.display()
        ),
    )
}

/// The files and folders a run writes into `--out`: an earlier run's are removed when
/// a run starts, so the folder never mixes two runs.
pub const OUTPUTS: [&str; 8] = [
    checkpoint::FILE,
    "series.csv",
    "series.parquet",
    "series.nc",
    "summary.json",
    "prepared.data",
    "plot.png",
    "vtk",
];

/// What a run leaves besides its files.
pub struct Outcome {
    pub rows: Vec<Row>,
    pub stages: Vec<StageReport>,
    pub warnings: Vec<String>,
    pub particles: usize,
    pub steps: u64,
    pub dt: f64,
    pub contact_time: f64,
    pub interrupted: bool,
}

/// Runs a validated scene into `out` (created once the set-up has succeeded, so a
/// scene refused at set-up writes nothing), with the default checkpoints.
pub fn run_scene(
    scene: &Scene,
    out: &Path,
    quiet: bool,
    threads: Option<usize>,
) -> Result<Outcome, Failure> {
    run_scene_with(scene, out, quiet, threads, Checkpoints::default())
}

/// [`run_scene`] with the checkpoints' interval, or resuming from the checkpoint in
/// `out`.
pub fn run_scene_with(
    scene: &Scene,
    out: &Path,
    quiet: bool,
    threads: Option<usize>,
    checkpoints: Checkpoints,
) -> Result<Outcome, Failure> {
    scene.validate().or_fail(Kind::BadInput)?;
    let m = checkpoints.minutes;
    if !(m > 0.0 && m.is_finite()) {
        return Err(Failure::bad_input(format!(
            "--checkpoint-minutes: {m} (valid: > 0 and finite, e.g. 10; a checkpoint is \
             also written at the end of every stage)"
        )));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(scene.threads))
        .build()
        .or_fail(Kind::Io)?;
    let threads = pool.current_num_threads();
    let runner = Runner {
        scene,
        out,
        quiet,
        threads,
        checkpoints,
    };
    pool.install(|| runner.run())
}

struct Runner<'a> {
    scene: &'a Scene,
    out: &'a Path,
    quiet: bool,
    threads: usize,
    checkpoints: Checkpoints,
}

impl Runner<'_> {
    fn run(self) -> Result<Outcome, Failure> {
        let started = Instant::now();
        let stop = stop_flag();
        let mut exp = Experiment::new(self.scene, stop.clone()).or_fail(Kind::BadInput)?;
        // Claimed before the first step: a read-only or busy folder fails now, not
        // after the simulation. A resumed run keeps what the run it continues wrote.
        let resume = self.checkpoints.resume;
        let earlier: &[&str] = if resume { &[] } else { &OUTPUTS };
        let (_claim, removed) = OutDir::claim(self.out, earlier)?;
        if !removed.is_empty() && !resume {
            eprintln!(
                "note: removed {} file(s) of an earlier run in {}",
                removed.len(),
                self.out.display()
            );
        }
        let path = self.out.join(checkpoint::FILE);
        let from = if resume {
            let (saved, engine) = checkpoint::read(&path, checkpoint::scene_hash(self.scene))
                .or_fail(Kind::BadInput)?;
            exp.restore(&saved.at, saved.driver, &engine)
                .map_err(|e| Failure::bad_input(format!("--resume: {}: {e}", path.display())))?;
            eprintln!(
                "note: resuming from {} ({}, step {})",
                path.display(),
                saved.at.describe(),
                exp.sys.counters().steps
            );
            Some(saved.at)
        } else {
            None
        };
        let every = Duration::from_secs_f64(60.0 * self.checkpoints.minutes);
        exp.checkpoint = Some(Checkpointing::new(path.clone(), every, self.scene));
        let bar = if self.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(1000)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:>24} [{bar:30}] {percent:>3}%  strain {msg}  ETA {eta}",
            )
            .or_fail(Kind::Io)?
            .progress_chars("=> "),
        );
        let mut progress = |label: &str, fraction: Option<f64>, strain: f64| {
            bar.set_prefix(label.to_string());
            if let Some(f) = fraction {
                bar.set_position((f * 1000.0) as u64);
            }
            bar.set_message(format!("{strain:+.4e}"));
        };
        let out = &self.scene.output;
        if let Some(per) = out.rows_per_stage.checked_div(out.vtk_per_stage) {
            let dir = self.out.join("vtk");
            std::fs::create_dir_all(&dir)
                .map_err(|e| Failure::io(format!("{}: {e}", dir.display())))?;
            exp.vtk = Some((dir, per.max(1)));
        }
        let result = self.simulate(&mut exp, &mut progress, started, from);
        bar.finish_and_clear();
        let interrupted = stop.load(std::sync::atomic::Ordering::Relaxed);
        // Whatever happened, keep what was reached.
        self.write_outputs(&exp, started, interrupted)?;
        for w in &exp.warnings {
            eprintln!("warning: {w}");
        }
        result?;
        if !interrupted {
            // Finished: nothing is left to resume.
            match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(Failure::io(format!("{}: {e}", path.display())))
                }
                _ => {}
            }
        }
        Ok(Outcome {
            particles: exp.sys.particles().len(),
            steps: exp.sys.counters().steps,
            dt: exp.sys.dt(),
            contact_time: exp.sys.contact_time(),
            interrupted,
            rows: exp.rows,
            stages: exp.stages,
            warnings: exp.warnings,
        })
    }

    /// The preparation, then the stages while nothing stops them, from the start or
    /// from where a checkpoint stands (`from`). A failed step leaves a report of its
    /// stage (`"failed: …"`) for the summary.
    fn simulate(
        &self,
        exp: &mut Experiment,
        progress: &mut ProgressFn,
        started: Instant,
        from: Option<Position>,
    ) -> Result<(), Failure> {
        let fresh = from.is_none();
        let (first, mut inside) = match from {
            None => (0, None),
            Some(Position::Preparation(st)) => {
                if !self.prepare(exp, progress, Some(st))? {
                    return Ok(());
                }
                (0, None)
            }
            Some(Position::Stage { index, progress }) => (index, Some(*progress)),
            Some(Position::Before(k)) => (k, None),
        };
        if fresh && !self.prepare(exp, progress, None)? {
            return Ok(());
        }
        if first == 0 && inside.is_none() {
            self.check_prepared(exp)?;
        }
        for k in first..self.scene.stages.len() {
            let steps0 = exp.sys.counters().steps;
            let result = match inside.take() {
                Some(st) => exp.continue_stage(k, st, progress),
                None => exp.run_stage(k, progress),
            };
            if let Err(e) = result {
                let label = exp.stage_label(k);
                let steps = exp.sys.counters().steps - steps0;
                exp.stages.push(StageReport::failed(&label, steps, &e));
                let s = &self.scene.stages[k];
                let mut what = format!("{:?}, rate = {:e}", s.path, s.rate);
                if let Some(e) = s.strain {
                    what += &format!(", strain = {e}");
                }
                return Err(failure(exp, format!("{label} ({what}): {e}")));
            }
            // An interrupted stage wrote its checkpoint inside it, where it stopped.
            if !exp.stages.last().is_some_and(StageReport::is_interrupted) {
                exp.save_checkpoint(Position::Before(k + 1))
                    .or_fail(Kind::Io)?;
            }
            self.write_outputs(exp, started, false)?;
            if exp.stopped() {
                break;
            }
        }
        Ok(())
    }

    /// The preparation, from its start or from a checkpoint's state, and the prepared
    /// packing saved; false when Ctrl-C or SIGTERM stopped the run.
    fn prepare(
        &self,
        exp: &mut Experiment,
        progress: &mut ProgressFn,
        from: Option<PrepProgress>,
    ) -> Result<bool, Failure> {
        let result = match from {
            Some(st) => exp.continue_preparation(st, progress),
            None => exp.prepare(progress),
        };
        if let Err(e) = result {
            // The preparation starts at step 0.
            let steps = exp.sys.counters().steps;
            exp.stages
                .push(StageReport::failed("preparation", steps, &e));
            return Err(failure(
                exp,
                format!("preparation ({}): {e}", self.preparation_target()),
            ));
        }
        let saved = self.out.join("prepared.data");
        let data = exp.packing().to_lammps_data();
        atomically(&saved, |tmp| {
            std::fs::write(tmp, &data).map_err(|e| e.to_string())
        })
        .or_fail(Kind::Io)?;
        if exp.stages.last().is_some_and(StageReport::is_interrupted) {
            return Ok(false);
        }
        exp.save_checkpoint(Position::Before(0)).or_fail(Kind::Io)?;
        Ok(!exp.stopped())
    }

    fn preparation_target(&self) -> String {
        let prep = &self.scene.preparation;
        match (prep.pressure, prep.volume_fraction) {
            (Some(p), _) => format!("pressure = {p:e}"),
            (_, Some(phi)) => format!("volume_fraction = {phi}"),
            _ => String::new(),
        }
    }

    /// The stages run on a packing in static equilibrium, or on purpose on another.
    fn check_prepared(&self, exp: &Experiment) -> Result<(), Failure> {
        let report = exp
            .stages
            .iter()
            .find(|r| r.name == "preparation")
            .ok_or_else(|| Failure::numerical("the preparation left no report"))?;
        if !report.is_equilibrium() && !self.scene.preparation.allow_unconverged {
            return Err(Failure::new(
                Kind::Unprepared,
                format!(
                    "the preparation ({}) did not reach static equilibrium: {}; \
                     the stages were not run (raise preparation.max_time, or set \
                     preparation.allow_unconverged = true to run them anyway)",
                    self.preparation_target(),
                    report.end
                ),
            ));
        }
        Ok(())
    }

    fn write_outputs(
        &self,
        exp: &Experiment,
        started: Instant,
        interrupted: bool,
    ) -> Result<(), Failure> {
        self.write_files(exp, started, interrupted)
            .or_fail(Kind::Io)
    }

    fn write_files(
        &self,
        exp: &Experiment,
        started: Instant,
        interrupted: bool,
    ) -> Result<(), String> {
        let table = series::table(&exp.rows);
        table.write_csv(&self.out.join("series.csv"))?;
        if self.scene.output.parquet {
            series::write_parquet(&table, &self.out.join("series.parquet"))?;
        }
        let scene_toml = toml::to_string(self.scene).map_err(|e| e.to_string())?;
        if self.scene.output.netcdf {
            series::write_netcdf(
                &exp.rows,
                &scene_toml,
                &self.scene.units,
                &self.out.join("series.nc"),
            )?;
        }
        let mut warnings = exp.warnings.clone();
        if self.scene.output.plot && exp.rows.len() > 1 {
            if let Err(e) =
                plot::run_series(&self.out.join("plot.png"), &exp.rows, &self.scene.units)
            {
                warnings.push(e);
            }
        }
        let wall = started.elapsed().as_secs_f64();
        let n = exp.sys.particles().len();
        let steps = exp.sys.counters().steps;
        let summary = Summary {
            grainlaw_version: env!("CARGO_PKG_VERSION"),
            scene: self.scene,
            particles: n,
            dt: exp.sys.dt(),
            contact_time: exp.sys.contact_time(),
            steps,
            wall_time: wall,
            particle_steps_per_second: n as f64 * steps as f64 / wall.max(1e-9),
            threads: self.threads,
            interrupted,
            stages: &exp.stages,
            warnings: &warnings,
        };
        let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
        let path = self.out.join("summary.json");
        atomically(&path, |tmp| {
            std::fs::write(tmp, &json).map_err(|e| e.to_string())
        })
    }
}

/// A failed preparation or stage: an I/O failure when writing a checkpoint failed,
/// else a numerical one.
fn failure(exp: &Experiment, message: String) -> Failure {
    match exp.checkpoint.as_ref().and_then(|c| c.failed.as_ref()) {
        Some(_) => Failure::io(message),
        None => Failure::numerical(message),
    }
}
