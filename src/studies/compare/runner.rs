//! Running a compare file by its [`Plan`]: per seed one common preparation (for the
//! variants that share it) and one own preparation per other variant, then every path
//! of every variant from its prepared state, all on rayon (one RVE per task) with one
//! progress bar; or one task of the plan alone (a Slurm array task, [`run_task`]).
//!
//! With a [`Store`] each preparation and each run is kept in its task's folder
//! (`tasks/INDEX/`) as it finishes, and a resumed compare takes them from there.

use super::file::{CompareFile, Preparation};
use super::stats::{normal_histogram, HISTOGRAM_BINS};
use crate::cli::failure::{Failure, Kind};
use crate::driver::checkpoint;
use crate::driver::experiment::{Experiment, Row};
use crate::studies::plan::{folder, pool, PlanFile, Store, Study, Task, Work};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// One path of one variant at one seed.
#[derive(Clone, Serialize, Deserialize)]
pub struct Run {
    pub variant: usize,
    pub seed: usize,
    pub path: usize,
    /// The prepared row first, then the path's.
    pub rows: Vec<Row>,
    /// Contact-normal density against the polar angle from z at the end of the path
    /// ([`HISTOGRAM_BINS`] bins over [0, π/2], 1 = isotropic).
    pub end_histogram: [f64; HISTOGRAM_BINS],
}

/// What a compare run produced.
pub struct Outcome {
    /// Every run, ordered by variant, then seed, then path.
    pub runs: Vec<Run>,
    pub warnings: Vec<String>,
}

/// One preparation: the common one of seed k, or a variant's own.
struct Job {
    seed: usize,
    /// The variants run from it.
    variants: Vec<usize>,
    /// `None`: the common preparation (base law); `Some(v)`: variant v's own.
    own: Option<usize>,
}

fn jobs(file: &CompareFile) -> Vec<Job> {
    let shared: Vec<usize> = (0..file.variants.len())
        .filter(|&v| file.variants[v].preparation == Preparation::Shared)
        .collect();
    let mut jobs = Vec::new();
    for seed in 0..file.seeds {
        if !shared.is_empty() {
            jobs.push(Job {
                seed,
                variants: shared.clone(),
                own: None,
            });
        }
        for (v, variant) in file.variants.iter().enumerate() {
            if variant.preparation == Preparation::Own {
                jobs.push(Job {
                    seed,
                    variants: vec![v],
                    own: Some(v),
                });
            }
        }
    }
    jobs
}

/// The number of preparations and path runs, for the progress bar.
pub fn task_count(file: &CompareFile) -> u64 {
    Plan::new(file).tasks.len() as u64
}

/// A compare file's plan (see [`crate::studies::plan`]): the preparations, then every
/// path of every variant from its preparation.
pub struct Plan {
    jobs: Vec<Job>,
    pub tasks: Vec<Task>,
    /// Per task, the key its result is kept under: the hash of its preparation's scene,
    /// and for a run that of its variant's scene and its path.
    keys: Vec<u64>,
}

impl Plan {
    pub fn new(file: &CompareFile) -> Plan {
        let jobs = jobs(file);
        let mut tasks = Vec::new();
        let mut keys = Vec::new();
        for (j, job) in jobs.iter().enumerate() {
            tasks.push(Task {
                index: j,
                work: Work::Prepare { job: j },
                name: format!("prepare {}", job_name(file, job)),
                after: vec![],
                outputs: vec![folder(j).join("state.bin").display().to_string()],
            });
            keys.push(checkpoint::scene_hash(&prep_scene(file, job)));
        }
        for (j, job) in jobs.iter().enumerate() {
            for &variant in &job.variants {
                for path in 0..file.paths.len() {
                    let index = tasks.len();
                    let scene = file.scene(variant, job.seed);
                    tasks.push(Task {
                        index,
                        work: Work::Run {
                            job: j,
                            variant,
                            path,
                        },
                        name: format!(
                            "\"{}\" seed {} {}",
                            file.variants[variant].name,
                            file.seed(job.seed),
                            crate::studies::table::path_name(&file.paths[path])
                        ),
                        after: vec![j],
                        outputs: vec![folder(index).join("run.bin").display().to_string()],
                    });
                    keys.push(checkpoint::fnv1a(&format!(
                        "{:016x} {:016x} path {path}",
                        keys[j],
                        checkpoint::scene_hash(&scene)
                    )));
                }
            }
        }
        Plan { jobs, tasks, keys }
    }

    /// `plan.json` of this plan; `dir` is where the compare file's relative paths are
    /// read from.
    pub fn file(&self, file: &CompareFile, dir: PathBuf) -> PlanFile {
        let keys: String = self.keys.iter().map(|k| format!("{k:016x} ")).collect();
        PlanFile {
            grainlaw_version: env!("CARGO_PKG_VERSION").to_string(),
            study: Study::Compare,
            input: file.text.clone(),
            input_dir: dir,
            key: format!("{:016x}", checkpoint::fnv1a(&keys)),
            tasks: self.tasks.clone(),
        }
    }
}

fn prep_scene(file: &CompareFile, job: &Job) -> crate::scene::Scene {
    match job.own {
        Some(v) => file.scene(v, job.seed),
        None => file.base_scene(job.seed),
    }
}

fn job_name(file: &CompareFile, job: &Job) -> String {
    match job.own {
        Some(v) => format!(
            "variant \"{}\", seed {}",
            file.variants[v].name,
            file.seed(job.seed)
        ),
        None => format!("common preparation, seed {}", file.seed(job.seed)),
    }
}

struct Runner<'a> {
    file: &'a CompareFile,
    plan: Plan,
    bar: &'a ProgressBar,
    stop: Arc<AtomicBool>,
    store: Option<&'a Store>,
    /// What a resumed compare took from the store: preparations, and runs.
    taken: [AtomicUsize; 2],
}

/// A run's result and the warnings of its stage.
type RunResult = (Run, Vec<String>);
/// A preparation's runs and the warnings of it and them.
type JobResult = Result<(Vec<Run>, Vec<String>), Failure>;

impl Runner<'_> {
    fn interrupted(&self) -> Failure {
        Failure::new(Kind::Interrupted, "interrupted: nothing written")
    }

    /// Preparation `j`, taken from the store when it is there; refused when it did not
    /// reach static equilibrium (and the base scene does not accept that).
    fn prepare(&self, j: usize) -> Result<(Experiment, Vec<String>), Failure> {
        let (file, job, task) = (self.file, &self.plan.jobs[j], &self.plan.tasks[j]);
        let scene = prep_scene(file, job);
        let what = job_name(file, job);
        let failed = |e: String| Failure::numerical(format!("{what}: {e}"));
        let kept = match self.store {
            Some(s) => s.take_state(
                &task.outputs[0],
                self.plan.keys[j],
                &scene,
                self.stop.clone(),
            )?,
            None => None,
        };
        let kept_none = kept.is_none();
        let exp = match kept {
            Some(exp) => {
                self.taken[0].fetch_add(1, Ordering::Relaxed);
                exp
            }
            None => {
                let mut exp = Experiment::new(&scene, self.stop.clone()).map_err(failed)?;
                exp.prepare(&mut |_, _, _| {}).map_err(failed)?;
                if exp.stopped() {
                    return Err(self.interrupted());
                }
                exp
            }
        };
        let report = &exp.stages[exp.stages.len() - 1];
        if !report.is_equilibrium() && !scene.preparation.allow_unconverged {
            return Err(Failure::new(
                Kind::Unprepared,
                format!(
                    "{what}: the preparation did not reach static equilibrium: {}; nothing \
                     was compared (raise preparation.max_time, or set \
                     preparation.allow_unconverged = true)",
                    report.end
                ),
            ));
        }
        // Kept once accepted: a refused preparation leaves its task unfinished.
        if let Some(s) = self.store.filter(|_| kept_none) {
            s.keep_state(&task.outputs[0], self.plan.keys[j], &exp)?;
        }
        self.bar.inc(1);
        let warnings = exp
            .warnings
            .iter()
            .map(|w| format!("{what}: {w}"))
            .collect();
        Ok((exp, warnings))
    }

    /// Run task `index` (a path of a variant) from its preparation `exp`.
    fn run(&self, index: usize, exp: &Experiment) -> Result<RunResult, Failure> {
        let task = &self.plan.tasks[index];
        let Work::Run { job, variant, path } = task.work else {
            unreachable!("a run task")
        };
        let key = self.plan.keys[index];
        if let Some(done) = match self.store {
            Some(s) => s.take(&task.outputs[0], key)?,
            None => None,
        } {
            self.taken[1].fetch_add(1, Ordering::Relaxed);
            self.bar.inc(1);
            return Ok(done);
        }
        let file = self.file;
        let seed = self.plan.jobs[job].seed;
        let mut e = exp.clone();
        e.scene = file.scene(variant, seed);
        let label = format!(
            "variant \"{}\", seed {}, path {}",
            file.variants[variant].name,
            file.seed(seed),
            e.stage_label(path)
        );
        let before = e.warnings.len();
        e.run_stage(path, &mut |_, _, _| {})
            .map_err(|err| Failure::numerical(format!("{label}: {err}")))?;
        if e.stopped() {
            return Err(self.interrupted());
        }
        let snapshot = e.sys.snapshot();
        let w: Vec<String> = e.warnings[before..]
            .iter()
            .map(|w| format!("{label}: {w}"))
            .collect();
        let done = (
            Run {
                variant,
                seed,
                path,
                rows: e.rows,
                end_histogram: normal_histogram(&snapshot),
            },
            w,
        );
        if let Some(s) = self.store {
            s.keep(&task.outputs[0], key, &done)?;
        }
        self.bar.inc(1);
        Ok(done)
    }

    /// Preparation `j` and every run from it, in parallel.
    fn job(&self, j: usize) -> JobResult {
        let (exp, mut warnings) = self.prepare(j)?;
        let runs: Vec<usize> = self
            .plan
            .tasks
            .iter()
            .filter(|t| matches!(t.work, Work::Run { job, .. } if job == j))
            .map(|t| t.index)
            .collect();
        let done = runs
            .par_iter()
            .map(|&i| self.run(i, &exp))
            .collect::<Result<Vec<_>, Failure>>()?;
        let mut out = Vec::new();
        for (r, w) in done {
            out.push(r);
            warnings.extend(w);
        }
        Ok((out, warnings))
    }

    fn all(&self) -> Result<Outcome, Failure> {
        let mut results: Vec<JobResult> = (0..self.plan.jobs.len())
            .into_par_iter()
            .map(|j| self.job(j))
            .collect();
        let mut runs = Vec::new();
        let mut warnings = Vec::new();
        // An unconverged preparation is reported before a failure it may have caused.
        if let Some(k) = results
            .iter()
            .position(|r| matches!(r, Err(f) if f.kind == Kind::Unprepared))
        {
            results.swap_remove(k)?;
        }
        for r in results {
            let (rs, ws) = r?;
            runs.extend(rs);
            warnings.extend(ws);
        }
        runs.sort_by_key(|r| (r.variant, r.seed, r.path));
        Ok(Outcome { runs, warnings })
    }

    /// One task of the plan alone: a preparation keeps its state; a run runs from its
    /// preparation as that task kept it.
    fn task(&self, index: usize) -> Result<(), Failure> {
        match self.plan.tasks[index].work {
            Work::Prepare { job } => self.prepare(job).map(|_| ()),
            Work::Run { job, .. } => {
                let prep = &self.plan.tasks[job];
                if !prep.finished(&self.store.expect("a task has a store").out) {
                    return Err(Failure::bad_input(format!(
                        "task {index} ({}) needs task {job} ({}), which has not finished",
                        self.plan.tasks[index].name, prep.name
                    )));
                }
                let (exp, _) = self.prepare(job)?;
                self.run(index, &exp).map(|_| ())
            }
            _ => unreachable!("a compare plan has preparations and runs"),
        }
    }
}

fn runner<'a>(file: &'a CompareFile, bar: &'a ProgressBar, store: Option<&'a Store>) -> Runner<'a> {
    Runner {
        file,
        plan: Plan::new(file),
        bar,
        stop: crate::cli::run::stop_flag(),
        store,
        taken: Default::default(),
    }
}

/// Runs every preparation and path of the compare file in parallel (one RVE per rayon
/// task) with one progress bar; `threads` overrides the base scene's. With a store,
/// keeps what finishes there (and takes what it kept, when resuming).
pub fn run_compare(
    file: &CompareFile,
    threads: Option<usize>,
    quiet: bool,
    store: Option<&Store>,
) -> Result<Outcome, Failure> {
    let pool = pool(threads.unwrap_or(file.base.threads))?;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(task_count(file))
    };
    bar.set_style(
        ProgressStyle::with_template(
            "compare [{bar:30}] {pos}/{len} runs (preparations, paths)  ETA {eta}",
        )
        .map_err(|e| Failure::io(e.to_string()))?
        .progress_chars("=> "),
    );
    let runner = runner(file, &bar, store);
    let result = pool.install(|| runner.all());
    bar.finish_and_clear();
    if let Some(s) = store.filter(|s| s.resume) {
        let [preps, runs] = runner.taken.each_ref().map(|t| t.load(Ordering::Relaxed));
        let n = runner.plan.jobs.len();
        eprintln!(
            "note: resumed: {preps} of {n} preparations and {runs} of {} runs taken from {}",
            runner.plan.tasks.len() - n,
            s.out.join(crate::studies::plan::TASKS).display()
        );
    }
    if runner.stop.load(Ordering::Relaxed) {
        return Err(runner.interrupted());
    }
    result
}

/// Runs task `index` of the compare file's plan alone, keeping its result in `store`.
pub fn run_task(
    file: &CompareFile,
    store: &Store,
    index: usize,
    threads: usize,
) -> Result<(), Failure> {
    let bar = ProgressBar::hidden();
    let runner = runner(file, &bar, Some(store));
    let result = pool(threads)?.install(|| runner.task(index));
    if runner.stop.load(Ordering::Relaxed) {
        return Err(runner.interrupted());
    }
    result
}
