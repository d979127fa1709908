//! A study (a sweep of `grainlaw table`, a `grainlaw compare`) cut into tasks that run
//! apart: the preparations first, then the runs from the prepared states. Locally the
//! tasks run on rayon; on a cluster each is one Slurm array task (`grainlaw task DIR
//! INDEX`). Either way a task keeps what it finished in `tasks/INDEX/` of the study's
//! `--out`, each file written whole under a temporary name and renamed, and the
//! outputs are made from there in task order, so that they do not depend on where or
//! when a task ran.

use crate::cli::failure::Failure;
use crate::driver::checkpoint::{self, Position};
use crate::driver::experiment::Experiment;
use crate::scene::Scene;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The plan in a study's `--out`.
pub const PLAN: &str = "plan.json";
/// The folder of the tasks' results in a study's `--out`.
pub const TASKS: &str = "tasks";

/// Which command planned the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Study {
    Table,
    Compare,
}

impl Study {
    /// The output whose presence says the study's outputs are written.
    pub fn main_output(self) -> &'static str {
        match self {
            Study::Table => "table.csv",
            Study::Compare => "compare.csv",
        }
    }
}

/// What a task does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Work {
    /// `table`: prepares the states `first .. first + count` of the sweep, each from the
    /// one before it (the first from the gas).
    Chain { first: usize, count: usize },
    /// `table`: the tangent of one prepared state.
    Probe { state: usize },
    /// `table`: one path (its stages) from one prepared state.
    Path { state: usize, path: usize },
    /// `compare`: one preparation (the common one of a seed, or a variant's own).
    Prepare { job: usize },
    /// `compare`: one path of one variant from its preparation.
    Run {
        job: usize,
        variant: usize,
        path: usize,
    },
}

/// One task of a plan.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Task {
    pub index: usize,
    #[serde(flatten)]
    pub work: Work,
    /// What it is, for people: `chain p960…p60`, `triaxial p240`.
    pub name: String,
    /// The tasks that must have finished before it starts.
    pub after: Vec<usize>,
    /// The files it leaves when it has finished, relative to `--out`.
    pub outputs: Vec<String>,
}

impl Task {
    /// A preparation (the runs wait for them).
    pub fn prepares(&self) -> bool {
        matches!(self.work, Work::Chain { .. } | Work::Prepare { .. })
    }

    /// Whether it has finished: all its files are there.
    pub fn finished(&self, out: &Path) -> bool {
        self.outputs.iter().all(|f| out.join(f).exists())
    }
}

/// The folder of task `index`'s results, relative to `--out`.
pub fn folder(index: usize) -> PathBuf {
    Path::new(TASKS).join(index.to_string())
}

/// `plan.json`: the study's input as given (so that a task needs nothing but the
/// folder), and its tasks.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlanFile {
    pub grainlaw_version: String,
    pub study: Study,
    /// The study's file as given (TOML).
    pub input: String,
    /// The folder its relative paths (a variant's `scene = "..."`) are read from.
    pub input_dir: PathBuf,
    /// A hash of the scenes the tasks run, as parsed: a plan of a study changed since
    /// is refused by `--resume`.
    pub key: String,
    pub tasks: Vec<Task>,
}

impl PlanFile {
    /// Writes `out/plan.json` atomically.
    pub fn write(&self, out: &Path) -> Result<(), String> {
        let json = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        crate::outputs::atomically(&out.join(PLAN), |tmp| {
            std::fs::write(tmp, &json).map_err(|e| e.to_string())
        })
    }

    /// Reads `out/plan.json`, refusing a plan of another grainlaw version.
    pub fn read(out: &Path) -> Result<PlanFile, String> {
        let file = out.join(PLAN);
        let text = std::fs::read_to_string(&file).map_err(|e| {
            format!(
                "{}: {e} (a study planned by `grainlaw table` or `grainlaw compare` has one \
                 until it has written its outputs)",
                file.display()
            )
        })?;
        let plan: PlanFile =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", file.display()))?;
        if plan.grainlaw_version != env!("CARGO_PKG_VERSION") {
            return Err(format!(
                "{}: planned by grainlaw {}, this is {}: plan the study again",
                file.display(),
                plan.grainlaw_version,
                env!("CARGO_PKG_VERSION")
            ));
        }
        Ok(plan)
    }

    /// Refuses, for `--resume`, a plan kept in `out` that is not this one.
    pub fn check_kept(&self, out: &Path) -> Result<(), String> {
        if !out.join(PLAN).exists() {
            return Ok(());
        }
        let kept = PlanFile::read(out)?;
        if kept.study != self.study || kept.key != self.key || kept.tasks != self.tasks {
            return Err(format!(
                "--resume: {} is the plan of another study (or of this one before it was \
                 changed); run without --resume to start afresh",
                out.join(PLAN).display()
            ));
        }
        Ok(())
    }

    /// The task of index `index`.
    pub fn task(&self, index: &str) -> Result<&Task, String> {
        index
            .parse::<usize>()
            .ok()
            .and_then(|i| self.tasks.get(i))
            .ok_or_else(|| {
                format!(
                    "task {index:?}: must be `merge` or an index from 0 to {} (plan.json)",
                    self.tasks.len().saturating_sub(1)
                )
            })
    }

    /// The tasks not finished in `out`, named, for a merge's refusal.
    pub fn unfinished(&self, out: &Path) -> Vec<String> {
        self.tasks
            .iter()
            .filter(|t| !t.finished(out))
            .map(|t| format!("{} ({})", t.index, t.name))
            .collect()
    }
}

/// Where a study keeps what its tasks finished (their folders in `out`), to resume
/// after Ctrl-C, SIGTERM or SIGKILL, or to be merged from a cluster's tasks.
#[derive(Clone, Debug)]
pub struct Store {
    /// The study's `--out`.
    pub out: PathBuf,
    /// Take the finished results found there.
    pub resume: bool,
}

/// A finished result in the store, with the key of what it was run from.
#[derive(Serialize, Deserialize)]
struct Finished<T> {
    grainlaw_version: String,
    key: u64,
    value: T,
}

impl Store {
    /// The result kept in `file` (relative to `out`) under `key`, if resuming and it is
    /// there; refused when it was written by another version or for another study.
    pub fn take<T: DeserializeOwned>(&self, file: &str, key: u64) -> Result<Option<T>, Failure> {
        let path = self.out.join(file);
        if !self.resume || !path.exists() {
            return Ok(None);
        }
        let bytes =
            std::fs::read(&path).map_err(|e| Failure::io(format!("{}: {e}", path.display())))?;
        let f: Finished<T> = rmp_serde::from_slice(&bytes).map_err(|e| {
            Failure::bad_input(format!("--resume: {} is damaged: {e}", path.display()))
        })?;
        if f.grainlaw_version != env!("CARGO_PKG_VERSION") || f.key != key {
            return Err(Failure::bad_input(format!(
                "--resume: {} was written by another grainlaw version or for another study \
                 (or this one was changed since); run without --resume to start afresh",
                path.display()
            )));
        }
        Ok(Some(f.value))
    }

    /// Keeps a finished result in `file` (relative to `out`) under `key`.
    pub fn keep<T: Serialize>(&self, file: &str, key: u64, value: &T) -> Result<(), Failure> {
        let f = Finished {
            grainlaw_version: env!("CARGO_PKG_VERSION").to_string(),
            key,
            value,
        };
        let bytes = rmp_serde::to_vec_named(&f).map_err(|e| Failure::io(e.to_string()))?;
        self.write(file, &bytes)
    }

    /// The prepared experiment kept in `file` under `key`, if resuming and it is there,
    /// as an experiment of `scene`.
    pub fn take_state(
        &self,
        file: &str,
        key: u64,
        scene: &Scene,
        stop: Arc<AtomicBool>,
    ) -> Result<Option<Experiment>, Failure> {
        let path = self.out.join(file);
        if !self.resume || !path.exists() {
            return Ok(None);
        }
        let (saved, engine) = checkpoint::read(&path, key).map_err(Failure::bad_input)?;
        let mut exp = Experiment::new(scene, stop).map_err(Failure::numerical)?;
        exp.restore(&saved.at, saved.driver, &engine)
            .map_err(|e| Failure::bad_input(format!("--resume: {}: {e}", path.display())))?;
        Ok(Some(exp))
    }

    /// Keeps a prepared experiment (a checkpoint before its first stage) in `file`.
    pub fn keep_state(&self, file: &str, key: u64, exp: &Experiment) -> Result<(), Failure> {
        let bytes = exp
            .checkpoint_bytes(Position::Before(0), key)
            .map_err(Failure::io)?;
        self.write(file, &bytes)
    }

    fn write(&self, file: &str, bytes: &[u8]) -> Result<(), Failure> {
        let path = self.out.join(file);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .map_err(|e| Failure::io(format!("{}: {e}", dir.display())))?;
        }
        checkpoint::write(&path, bytes).map_err(Failure::io)
    }
}

/// Once a study's outputs are written there is nothing left to resume: its plan and
/// its tasks' results are removed.
pub fn remove_kept(out: &Path) -> Result<(), Failure> {
    for kept in [TASKS, PLAN].map(|k| out.join(k)) {
        let gone = if kept.is_dir() {
            std::fs::remove_dir_all(&kept)
        } else if kept.exists() {
            std::fs::remove_file(&kept)
        } else {
            Ok(())
        };
        gone.map_err(|e| Failure::io(format!("{}: {e}", kept.display())))?;
    }
    Ok(())
}

/// The thread pool a study's tasks run on (`threads` 0: all cores).
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, Failure> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Failure::io(e.to_string()))
}
