//! Issue 16, a study cut into tasks: `grainlaw table` and `grainlaw compare` plan their
//! work (`plan.json`), `--slurm --dry-run` writes the job arrays and prints their
//! dependencies, and the tasks run apart with `grainlaw task DIR INDEX` (as Slurm array
//! tasks would, in separate processes), refused before what they wait for; the merge
//! refuses while a task is missing and then writes outputs byte-identical to the study
//! run in one process. (tests/slurm/run.sh does the same on a real Slurm.)
//!
//! Why byte-identical can be asked: every run is deterministic and independent of the
//! thread count, a prepared state is kept as a checkpoint that restores every bit of
//! it, and the merge orders the results by task, not by when they finished.

mod common;
use common::{fresh_dir, grainlaw};

use std::path::Path;
use std::process::{Command, Output};

const BAD_INPUT: i32 = 2;

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The plan's tasks: (kind, `after`) per index.
fn tasks(out: &Path) -> Vec<(String, Vec<u64>)> {
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    plan["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let after = t["after"].as_array().unwrap();
            (
                t["kind"].as_str().unwrap().to_string(),
                after.iter().map(|a| a.as_u64().unwrap()).collect(),
            )
        })
        .collect()
}

/// Runs every task of the study planned in `out` with `grainlaw task`, the runs first
/// (each refused: its preparation has not finished), then the preparations, then the
/// runs again, then the merge.
fn run_tasks_apart(out: &Path) {
    let all = tasks(out);
    let first_run = all.iter().position(|(_, after)| !after.is_empty()).unwrap();
    let o = grainlaw(&["task", s(out), &first_run.to_string()]);
    assert_eq!(o.status.code(), Some(BAD_INPUT), "{}", text(&o));
    assert!(text(&o).contains("has not finished"), "{}", text(&o));
    let o = grainlaw(&["task", s(out), "merge"]);
    assert_eq!(o.status.code(), Some(BAD_INPUT), "{}", text(&o));
    assert!(
        text(&o).contains(&format!(
            "{} of {} tasks have not finished",
            all.len(),
            all.len()
        )),
        "{}",
        text(&o)
    );
    let o = grainlaw(&["task", s(out), &all.len().to_string()]);
    assert_eq!(o.status.code(), Some(BAD_INPUT), "an index past the plan");
    for i in 0..all.len() {
        let o = grainlaw(&["task", s(out), &i.to_string()]);
        assert!(o.status.success(), "task {i}: {}", text(&o));
        let status = text(&grainlaw(&["status", s(out)]));
        assert!(
            status.contains(&format!("{} tasks: {} done, 0 running", all.len(), i + 1)),
            "after task {i}: {status}"
        );
    }
    let o = grainlaw(&["task", s(out), "merge"]);
    assert!(o.status.success(), "merge: {}", text(&o));
    let status = text(&grainlaw(&["status", s(out)]));
    assert!(status.contains("outputs written"), "{status}");
}

fn same_files(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        let x = std::fs::read(a.join(f)).unwrap_or_else(|e| panic!("{}: {e}", a.join(f).display()));
        let y = std::fs::read(b.join(f)).unwrap_or_else(|e| panic!("{}: {e}", b.join(f).display()));
        assert!(x == y, "{f} differs from the study run in one process");
    }
}

/// Two chains (the dense states, and a loose state prepared from the gas again), a
/// path per state. (No probe: it would take 40 s here; tests/slurm/run.sh runs probes as
/// tasks.)
const SWEEP: &str = r#"seed = 3
[particles]
count = 100
[contact.tangential]
model = "coulomb"
friction = 0.5
[preparation]
friction = 0.0
[sweep]
pressures = [200, 800]
[sweep.loose]
pressures = [400]
friction = 0.3
[[sweep.path]]
name = "triaxial"
path = "triaxial"
rate = 4e-5
strain = 0.01
"#;

#[test]
fn sweep_tasks_run_apart_merge_to_the_table_of_one_process() {
    let dir = fresh_dir("sweep");
    let sweep = dir.join("sweep.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let reference = dir.join("reference");
    let o = grainlaw(&["table", s(&sweep), "--out", s(&reference), "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    for kept in ["plan.json", "tasks"] {
        assert!(
            !reference.join(kept).exists(),
            "{kept} removed once written"
        );
    }

    let out = dir.join("out");
    let o = grainlaw(&[
        "table",
        s(&sweep),
        "--out",
        s(&out),
        "--slurm",
        "--dry-run",
        "--max-parallel",
        "3",
        "--cpus-per-task",
        "2",
        "--time",
        "1:00:00",
    ]);
    let said = text(&o);
    assert!(o.status.success(), "{said}");
    // 2 chains; 3 states × 1 path after them.
    let plan = tasks(&out);
    assert_eq!(plan.len(), 2 + 3, "{plan:?}");
    assert_eq!(plan[0], ("chain".to_string(), vec![]));
    assert_eq!(plan[1], ("chain".to_string(), vec![]));
    for (kind, after) in &plan[2..] {
        assert_eq!(kind, "path");
        assert_eq!(after.len(), 1, "a run waits for its state's chain");
    }
    // The loose state (prepared last in `states`) waits for the second chain.
    assert_eq!(plan[plan.len() - 1].1, [1]);
    assert!(
        said.contains("prepare=$(sbatch --parsable --array=0-1 "),
        "{said}"
    );
    assert!(
        said.contains("runs=$(sbatch --parsable --array=2-4%3 --dependency=afterok:$prepare "),
        "{said}"
    );
    assert!(
        said.contains("--kill-on-invalid-dep=yes --dependency=afterok:$prepare:$runs "),
        "{said}"
    );
    let script = std::fs::read_to_string(out.join("slurm/array.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=2-4%3",
        "#SBATCH --cpus-per-task=2",
        "#SBATCH --time=1:00:00",
    ] {
        assert!(script.contains(line), "{line} in\n{script}");
    }
    assert!(
        script.contains(" task ") && script.contains("\"$SLURM_ARRAY_TASK_ID\""),
        "{script}"
    );

    run_tasks_apart(&out);
    let mut files = vec!["table.csv", "table.nc", "params.json", "report.png"];
    let paths = ["paths/triaxial_p200.csv", "paths/triaxial_p800.csv"];
    files.extend(paths);
    same_files(&reference, &out, &files);

    // A plan kept is refused by a changed sweep's --resume.
    std::fs::write(&sweep, SWEEP.replace("strain = 0.01", "strain = 0.02")).unwrap();
    let o = grainlaw(&["table", s(&sweep), "--out", s(&out), "--resume", "--quiet"]);
    assert_eq!(o.status.code(), Some(BAD_INPUT), "{}", text(&o));
    assert!(text(&o).contains("plan of another study"), "{}", text(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two friction variants from one common preparation per seed, two seeds.
const COMPARE: &str = r#"seed = 5
[particles]
count = 100
[contact.tangential]
model = "coulomb"
friction = 0.5
[compare]
seeds = 2
[[compare.path]]
name = "triaxial"
path = "triaxial"
rate = 4e-5
strain = 0.01
[[compare.variant]]
name = "mu0.1"
contact.tangential = { friction = 0.1 }
[[compare.variant]]
name = "mu0.5"
contact.tangential = { friction = 0.5 }
"#;

#[test]
fn compare_tasks_run_apart_merge_to_the_compare_of_one_process() {
    let dir = fresh_dir("compare");
    let file = dir.join("compare.toml");
    std::fs::write(&file, COMPARE).unwrap();
    let reference = dir.join("reference");
    let o = grainlaw(&["compare", s(&file), "--out", s(&reference), "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!reference.join("tasks").exists(), "removed once written");

    let out = dir.join("out");
    let o = grainlaw(&[
        "compare",
        s(&file),
        "--out",
        s(&out),
        "--slurm",
        "--dry-run",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // 2 preparations (one per seed), then 2 variants × 2 seeds × 1 path.
    let plan = tasks(&out);
    assert_eq!(plan.len(), 2 + 4, "{plan:?}");
    assert!(plan[..2]
        .iter()
        .all(|(k, a)| k == "prepare" && a.is_empty()));
    assert!(plan[2..].iter().all(|(k, a)| k == "run" && a.len() == 1));
    run_tasks_apart(&out);
    same_files(
        &reference,
        &out,
        &[
            "compare.csv",
            "summary.json",
            "curves.nc",
            "compare.png",
            "curves/mu0.1.csv",
            "curves/mu0.5.csv",
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `grainlaw compare` killed with SIGKILL once a run is kept: `--resume` takes the
/// preparations and runs kept (and says how many), runs the rest, and writes the outputs
/// of the compare uninterrupted, byte for byte.
#[test]
fn compare_killed_resumes_with_what_it_finished() {
    use std::os::unix::process::ExitStatusExt;
    use std::time::{Duration, Instant};
    let dir = fresh_dir("compare_kill");
    let file = dir.join("compare.toml");
    std::fs::write(&file, COMPARE).unwrap();
    let reference = dir.join("reference");
    let args = |out: &Path| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainlaw"));
        cmd.args([
            "compare",
            s(&file),
            "--out",
            s(out),
            "--quiet",
            "--threads",
            "1",
        ]);
        cmd
    };
    let o = args(&reference).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));

    let out = dir.join("out");
    let runs_kept = || {
        (0..6)
            .filter(|i| out.join(format!("tasks/{i}/run.bin")).exists())
            .count()
    };
    let mut child = args(&out).spawn().unwrap();
    let t0 = Instant::now();
    while runs_kept() == 0 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the compare ended first"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no run kept in 60 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    assert_eq!(child.wait().unwrap().signal(), Some(9));
    let kept = runs_kept();
    assert!((1..4).contains(&kept), "{kept} of 4 runs kept at the kill");
    assert!(!out.join("compare.csv").exists());

    let o = args(&out).arg("--resume").output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let note = text(&o);
    assert!(
        note.contains(&format!("{kept} of 4 runs taken")),
        "every kept run taken, none run again: {note}"
    );
    same_files(
        &reference,
        &out,
        &[
            "compare.csv",
            "summary.json",
            "curves.nc",
            "curves/mu0.1.csv",
            "curves/mu0.5.csv",
        ],
    );
    assert!(!out.join("tasks").exists(), "removed once written");
    std::fs::remove_dir_all(&dir).unwrap();
}
