//! `grainlaw run SCENE.toml --out DIR`: an element test from a scene file, with a
//! progress bar, writing the series (CSV, Parquet, NetCDF), a summary, VTK files and a
//! plot. Ctrl-C ends the current stage at the next step and writes what was reached.

use super::failure::{Failure, Kind, OrFail};
use super::outdir::OutDir;
use crate::driver::experiment::{Experiment, ProgressFn, Row, StageReport};
use crate::outputs::{atomically, plot, series};
use crate::scene::Scene;
use grainlaw_cg::invariants::{deviator, sym};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Matrix3;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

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
    let outcome = run_scene(&scene, &args.out, args.quiet, args.threads)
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
        return Err(interrupted(&args.out));
    }
    Ok(())
}

fn interrupted(out: &Path) -> Failure {
    Failure::new(
        Kind::Interrupted,
        format!(
            "interrupted (Ctrl-C or SIGTERM); the outputs reached so far are in {} \
             (\"interrupted\": true in summary.json)",
            out.display()
        ),
    )
}

/// The files and folders a run writes into `--out`: an earlier run's are removed when
/// a run starts, so the folder never mixes two runs.
pub const OUTPUTS: [&str; 7] = [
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
/// scene refused at set-up writes nothing).
pub fn run_scene(
    scene: &Scene,
    out: &Path,
    quiet: bool,
    threads: Option<usize>,
) -> Result<Outcome, Failure> {
    scene.validate().or_fail(Kind::BadInput)?;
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
    };
    pool.install(|| runner.run())
}

struct Runner<'a> {
    scene: &'a Scene,
    out: &'a Path,
    quiet: bool,
    threads: usize,
}

impl Runner<'_> {
    fn run(self) -> Result<Outcome, Failure> {
        let started = Instant::now();
        let stop = stop_flag();
        let mut exp = Experiment::new(self.scene, stop.clone()).or_fail(Kind::BadInput)?;
        // Claimed before the first step: a read-only or busy folder fails now, not
        // after the simulation.
        let (_claim, removed) = OutDir::claim(self.out, &OUTPUTS)?;
        if !removed.is_empty() {
            eprintln!(
                "note: removed {} file(s) of an earlier run in {}",
                removed.len(),
                self.out.display()
            );
        }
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
        let result = self.simulate(&mut exp, &mut progress, started);
        bar.finish_and_clear();
        let interrupted = stop.load(std::sync::atomic::Ordering::Relaxed);
        // Whatever happened, keep what was reached.
        self.write_outputs(&exp, started, interrupted)?;
        for w in &exp.warnings {
            eprintln!("warning: {w}");
        }
        result?;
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

    /// The preparation, then the stages while nothing stops them. A failed step
    /// leaves a report of its stage (`"failed: …"`) for the summary.
    fn simulate(
        &self,
        exp: &mut Experiment,
        progress: &mut ProgressFn,
        started: Instant,
    ) -> Result<(), Failure> {
        let prep = &self.scene.preparation;
        let target = match (prep.pressure, prep.volume_fraction) {
            (Some(p), _) => format!("pressure = {p:e}"),
            (_, Some(phi)) => format!("volume_fraction = {phi}"),
            _ => String::new(),
        };
        let steps0 = exp.sys.counters().steps;
        if let Err(e) = exp.prepare(progress) {
            let steps = exp.sys.counters().steps - steps0;
            exp.stages
                .push(StageReport::failed("preparation", steps, &e));
            return Err(Failure::numerical(format!("preparation ({target}): {e}")));
        }
        let saved = self.out.join("prepared.data");
        let data = exp.packing().to_lammps_data();
        atomically(&saved, |tmp| {
            std::fs::write(tmp, &data).map_err(|e| e.to_string())
        })
        .or_fail(Kind::Io)?;
        let report = &exp.stages[exp.stages.len() - 1];
        if exp.stopped() {
            return Ok(());
        }
        if !report.is_equilibrium() && !prep.allow_unconverged {
            return Err(Failure::new(
                Kind::Unprepared,
                format!(
                    "the preparation ({target}) did not reach static equilibrium: {}; \
                     the stages were not run (raise preparation.max_time, or set \
                     preparation.allow_unconverged = true to run them anyway)",
                    report.end
                ),
            ));
        }
        for k in 0..self.scene.stages.len() {
            let steps0 = exp.sys.counters().steps;
            if let Err(e) = exp.run_stage(k, progress) {
                let label = exp.stage_label(k);
                let steps = exp.sys.counters().steps - steps0;
                exp.stages.push(StageReport::failed(&label, steps, &e));
                let s = &self.scene.stages[k];
                let mut what = format!("{:?}, rate = {:e}", s.path, s.rate);
                if let Some(e) = s.strain {
                    what += &format!(", strain = {e}");
                }
                return Err(Failure::numerical(format!("{label} ({what}): {e}")));
            }
            self.write_outputs(exp, started, false)?;
            if exp.stopped() {
                break;
            }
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
            series::write_netcdf(&exp.rows, &scene_toml, &self.out.join("series.nc"))?;
        }
        let mut warnings = exp.warnings.clone();
        if self.scene.output.plot && exp.rows.len() > 1 {
            if let Err(e) = plot_series(&self.out.join("plot.png"), &exp.rows) {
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

fn plot_series(path: &Path, rows: &[Row]) -> Result<(), String> {
    let tests: Vec<&Row> = rows.iter().filter(|r| r.stage > 0).collect();
    // Strain of the tests: from the prepared state on.
    let prepared = rows
        .iter()
        .rfind(|r| r.stage == 0)
        .map_or(Matrix3::zeros(), |r| r.strain);
    let xs: Vec<f64> = tests
        .iter()
        .map(|r| {
            let e = deviator(&sym(&(r.strain - prepared)));
            (2.0 / 3.0 * e.component_mul(&e).sum()).sqrt()
        })
        .collect();
    let pts = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
        tests.iter().zip(&xs).map(|(r, &x)| (x, f(r))).collect()
    };
    plot::panels(
        path,
        &[
            plot::Panel {
                title: "stress path",
                x_label: "p",
                y_label: "q",
                curves: vec![(
                    "q(p)",
                    tests.iter().map(|r| (r.tensors.p, r.tensors.q)).collect(),
                )],
            },
            plot::Panel {
                title: "stress ratio",
                x_label: "deviatoric strain",
                y_label: "q/p",
                curves: vec![("q/p", pts(&|r| r.tensors.stress_ratio))],
            },
            plot::Panel {
                title: "fabric",
                x_label: "deviatoric strain",
                y_label: "signed deviatoric fabric",
                curves: vec![("anisotropy", pts(&|r| r.tensors.anisotropy))],
            },
        ],
    )
}
