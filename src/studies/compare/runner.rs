//! Running a compare file: per seed one common preparation (for the variants that share
//! it) and one own preparation per other variant, then every path of every variant
//! from its prepared state, all on rayon (one RVE per task) with one progress bar.

use super::file::{CompareFile, Preparation};
use super::stats::{normal_histogram, HISTOGRAM_BINS};
use crate::driver::experiment::{Experiment, Row};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// One path of one variant at one seed.
#[derive(Clone)]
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

/// Why a compare run ended without results.
#[derive(Debug)]
pub enum RunError {
    /// A preparation ended short of static equilibrium (and the base scene did not
    /// accept that with `preparation.allow_unconverged`).
    Unprepared(String),
    /// A step or a stage failed, or the run was interrupted.
    Failed(String),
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
    let runs = file.variants.len() * file.seeds * file.paths.len();
    (jobs(file).len() + runs) as u64
}

struct Runner<'a> {
    file: &'a CompareFile,
    bar: &'a ProgressBar,
    stop: Arc<AtomicBool>,
}

type JobResult = Result<(Vec<Run>, Vec<String>), RunError>;

impl Runner<'_> {
    fn job(&self, job: &Job) -> JobResult {
        let file = self.file;
        let scene = match job.own {
            Some(v) => file.scene(v, job.seed),
            None => file.base_scene(job.seed),
        };
        let what = match job.own {
            Some(v) => format!(
                "variant \"{}\", seed {}",
                file.variants[v].name,
                file.seed(job.seed)
            ),
            None => format!("common preparation, seed {}", file.seed(job.seed)),
        };
        let failed = |e: String| RunError::Failed(format!("{what}: {e}"));
        let mut exp = Experiment::new(&scene, self.stop.clone()).map_err(failed)?;
        exp.prepare(&mut |_, _, _| {}).map_err(failed)?;
        self.bar.inc(1);
        let report = &exp.stages[exp.stages.len() - 1];
        if exp.stopped() {
            return Err(RunError::Failed("interrupted".into()));
        }
        if !report.is_equilibrium() && !scene.preparation.allow_unconverged {
            return Err(RunError::Unprepared(format!(
                "{what}: the preparation did not reach static equilibrium: {}; nothing \
                 was compared (raise preparation.max_time, or set \
                 preparation.allow_unconverged = true)",
                report.end
            )));
        }
        let mut warnings: Vec<String> = exp
            .warnings
            .iter()
            .map(|w| format!("{what}: {w}"))
            .collect();
        let tasks: Vec<(usize, usize)> = job
            .variants
            .iter()
            .flat_map(|&v| (0..file.paths.len()).map(move |p| (v, p)))
            .collect();
        let runs = tasks
            .par_iter()
            .map(|&(v, p)| {
                let mut e = exp.clone();
                e.scene = file.scene(v, job.seed);
                let label = format!(
                    "variant \"{}\", seed {}, path {}",
                    file.variants[v].name,
                    file.seed(job.seed),
                    e.stage_label(p)
                );
                let before = e.warnings.len();
                e.run_stage(p, &mut |_, _, _| {})
                    .map_err(|err| RunError::Failed(format!("{label}: {err}")))?;
                if e.stopped() {
                    return Err(RunError::Failed("interrupted".into()));
                }
                self.bar.inc(1);
                let snapshot = e.sys.snapshot();
                let w: Vec<String> = e.warnings[before..]
                    .iter()
                    .map(|w| format!("{label}: {w}"))
                    .collect();
                Ok((
                    Run {
                        variant: v,
                        seed: job.seed,
                        path: p,
                        rows: e.rows,
                        end_histogram: normal_histogram(&snapshot),
                    },
                    w,
                ))
            })
            .collect::<Result<Vec<_>, RunError>>()?;
        let mut out = Vec::new();
        for (r, w) in runs {
            out.push(r);
            warnings.extend(w);
        }
        Ok((out, warnings))
    }

    fn run(self) -> Result<Outcome, RunError> {
        let jobs = jobs(self.file);
        let mut results: Vec<JobResult> = jobs.par_iter().map(|j| self.job(j)).collect();
        let mut runs = Vec::new();
        let mut warnings = Vec::new();
        // An unconverged preparation is reported before a failure it may have caused.
        if let Some(k) = results
            .iter()
            .position(|r| matches!(r, Err(RunError::Unprepared(_))))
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
}

/// Runs every preparation and path of the compare file in parallel (one RVE per rayon
/// task) with one progress bar; `threads` overrides the base scene's.
pub fn run_compare(
    file: &CompareFile,
    threads: Option<usize>,
    quiet: bool,
) -> Result<Outcome, RunError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(file.base.threads))
        .build()
        .map_err(|e| RunError::Failed(e.to_string()))?;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(task_count(file))
    };
    bar.set_style(
        ProgressStyle::with_template(
            "compare [{bar:30}] {pos}/{len} runs (preparations, paths)  ETA {eta}",
        )
        .map_err(|e| RunError::Failed(e.to_string()))?
        .progress_chars("=> "),
    );
    let stop = crate::cli::run::stop_flag();
    let runner = Runner {
        file,
        bar: &bar,
        stop: stop.clone(),
    };
    let result = pool.install(|| runner.run());
    bar.finish_and_clear();
    if stop.load(Ordering::Relaxed) {
        return Err(RunError::Failed("interrupted: nothing written".into()));
    }
    result
}
