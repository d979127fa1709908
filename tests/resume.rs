//! Issue 15, checkpoint and resume: a `grainlaw run` killed with SIGKILL in the middle
//! of a stage, or stopped by SIGTERM, and resumed with `--resume`, writes the series of
//! the run that was never interrupted, byte for byte; a checkpoint of another scene, a
//! damaged one, or none, is refused with exit code 2.
//!
//! Why bit for bit can be asked: the DEM step is deterministic and its sums are in a
//! fixed order (independent of the thread count), so a continuation from the complete
//! state (every pair's history and the pair order, the forces of the last evaluation,
//! the servo's integral, the energy bookkeeping) repeats every operation of the run it
//! continues. Any state left out (a tangential spring, the servo integral, a stage's
//! friction) makes a frictional packing under load diverge (it is chaotic), and the
//! CSV's 17-digit floats show it.

mod common;
use common::fresh_dir;

use grainlaw::driver::checkpoint::{self, Position};
use grainlaw::scene::Scene;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Exit codes (README, "Failures and exit codes").
const BAD_INPUT: i32 = 2;
const INTERRUPTED: i32 = 3;
const UNPREPARED: i32 = 5;
const IO: i32 = 6;

/// 100 frictional spheres, a triaxial compression and an unloading, each with its
/// stage friction (the law's coefficients are set again on resume), VTK frames (their
/// numbering continues).
const SCENE: &str = r#"seed = 3
[particles]
count = 100
[contact.normal]
model = "linear"
stiffness = 1e5
restitution = 0.5
[contact.tangential]
model = "coulomb"
friction = 0.5
[preparation]
pressure = 100.0
kinetic_ratio = 1e-3
[output]
plot = false
vtk_per_stage = 4
[[stage]]
name = "triaxial"
path = "triaxial"
rate = 1e-5
strain = 0.012
friction = 0.4
[[stage]]
name = "unloading"
path = "triaxial"
direction = "unloading"
rate = 1e-5
strain = 0.001
friction = 0.3
"#;

/// `grainlaw run SCENE --out OUT --quiet --threads 1 EXTRA…`.
fn grainlaw_run(scene: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainlaw"));
    cmd.arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--threads", "1"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    cmd
}

fn finish(cmd: &mut Command) -> (Option<i32>, String) {
    let o = cmd.output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn write_scene(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// The uninterrupted run, once per test binary: its folder.
fn reference() -> &'static PathBuf {
    static REF: OnceLock<PathBuf> = OnceLock::new();
    REF.get_or_init(|| {
        let dir = fresh_dir("reference");
        let scene = write_scene(&dir, SCENE);
        let out = dir.join("out");
        let (code, err) = finish(&mut grainlaw_run(&scene, &out, &[]));
        assert_eq!(code, Some(0), "{err}");
        assert!(
            !out.join(checkpoint::FILE).exists(),
            "a finished run removes its checkpoint"
        );
        out
    })
}

/// Starts the run with a checkpoint every 0.1 s and returns once it has written one
/// where `wanted` says (the child still running).
fn run_until(scene: &Path, out: &Path, wanted: impl Fn(&Position) -> bool, what: &str) -> Child {
    let hash = checkpoint::scene_hash(&Scene::from_toml(SCENE).unwrap());
    let mut child = grainlaw_run(scene, out, &["--checkpoint-minutes", "0.00167"])
        .spawn()
        .unwrap();
    let path = out.join(checkpoint::FILE);
    let t0 = Instant::now();
    loop {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before a checkpoint {what}"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(40),
            "no checkpoint {what} in 40 s"
        );
        // Renamed into place whole: a read sees the previous checkpoint or this one.
        if let Ok((saved, _)) = checkpoint::read(&path, hash) {
            if wanted(&saved.at) {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// [`run_until`] a checkpoint inside the first stage, and gone on past it.
fn run_until_mid_stage(scene: &Path, out: &Path) -> Child {
    let child = run_until(
        scene,
        out,
        |at| matches!(at, Position::Stage { index: 0, .. }),
        "inside its first stage",
    );
    // Past the checkpoint: steps that the resumed run must take again.
    std::thread::sleep(Duration::from_millis(150));
    child
}

/// What a resumed run must reproduce: every series row and VTK frame byte for byte,
/// and the summary's reports, warnings and step count.
fn assert_same_as_reference(out: &Path) {
    let reference = reference();
    let csv = std::fs::read(out.join("series.csv")).unwrap();
    let expected = std::fs::read(reference.join("series.csv")).unwrap();
    assert!(
        csv == expected,
        "series.csv differs from the uninterrupted run ({} vs {} bytes)",
        csv.len(),
        expected.len()
    );
    let frames = |dir: &Path| {
        let mut names: Vec<_> = std::fs::read_dir(dir.join("vtk"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        names
    };
    let names = frames(reference);
    assert_eq!(frames(out), names);
    assert!(names.len() >= 8, "VTK frames of both stages: {names:?}");
    for name in &names {
        let a = std::fs::read(out.join("vtk").join(name)).unwrap();
        let b = std::fs::read(reference.join("vtk").join(name)).unwrap();
        assert!(a == b, "vtk/{name:?} differs from the uninterrupted run");
    }
    let (s, r) = (summary(out), summary(reference));
    for key in ["stages", "warnings", "steps", "interrupted"] {
        assert_eq!(s[key], r[key], "summary.json {key}");
    }
    assert!(!out.join(checkpoint::FILE).exists());
}

/// SIGKILL (no handler runs: the process just ends) mid-stage, then `--resume`.
#[test]
fn sigkill_mid_stage_then_resume_is_bit_identical() {
    reference();
    let dir = fresh_dir("sigkill");
    let scene = write_scene(&dir, SCENE);
    let out = dir.join("out");
    let mut child = run_until_mid_stage(&scene, &out);
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(9), "killed by SIGKILL: {status:?}");
    let hash = checkpoint::scene_hash(&Scene::from_toml(SCENE).unwrap());
    let (saved, _) = checkpoint::read(&out.join(checkpoint::FILE), hash).unwrap();
    let Position::Stage { index, progress } = saved.at else {
        panic!(
            "the checkpoint left is not inside a stage: {}",
            saved.at.describe()
        );
    };
    let stage_steps = summary(reference())["stages"][index + 1]["steps"]
        .as_u64()
        .unwrap();
    assert!(
        progress.steps() > 0 && progress.steps() < stage_steps,
        "killed mid-stage: {} of {stage_steps} steps",
        progress.steps()
    );
    let (code, err) = finish(&mut grainlaw_run(&scene, &out, &["--resume"]));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("resuming from"), "{err}");
    assert_same_as_reference(&out);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// SIGTERM mid-stage: exit 3 with the outputs kept and the resume command named;
/// then `--resume` gives the uninterrupted run.
#[test]
fn sigterm_mid_stage_exits_interrupted_keeps_outputs_and_resumes() {
    reference();
    let dir = fresh_dir("sigterm");
    let scene = write_scene(&dir, SCENE);
    let out = dir.join("out");
    let child = run_until_mid_stage(&scene, &out);
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(INTERRUPTED), "{err}");
    assert!(
        err.contains("--resume"),
        "the resume command is named: {err}"
    );
    let s = summary(&out);
    assert_eq!(s["interrupted"], serde_json::Value::Bool(true));
    assert_eq!(s["stages"][1]["end"], "interrupted", "{}", s["stages"]);
    assert!(out.join("series.csv").exists() && out.join("prepared.data").exists());
    assert!(out.join(checkpoint::FILE).exists());
    let (code, err) = finish(&mut grainlaw_run(&scene, &out, &["--resume"]));
    assert_eq!(code, Some(0), "{err}");
    assert_same_as_reference(&out);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// SIGKILL during the preparation, then `--resume`: the preparation continues from its
/// checkpoint (its servo, its relaxation phase and its step count are in it) and the
/// outputs are the uninterrupted run's. The same run shows the output folder's lock
/// (issue 15, case 8): while the run lives, a second run and a `--resume` into its folder
/// are refused with the I/O exit code and the live process named, and nothing of the
/// live run is touched; the SIGKILL leaves the lock of a dead process, which the
/// `--resume` takes over (it does not refuse forever).
#[test]
fn sigkill_in_the_preparation_then_resume_is_bit_identical_and_the_lock_is_taken_over() {
    reference();
    let dir = fresh_dir("sigkill_prep");
    let scene = write_scene(&dir, SCENE);
    let out = dir.join("out");
    let mut child = run_until(
        &scene,
        &out,
        |at| matches!(at, Position::Preparation(_)),
        "inside the preparation",
    );
    let lock = out.join(grainlaw::cli::outdir::LOCK);
    let record = std::fs::read_to_string(&lock).unwrap();
    assert!(
        record.starts_with(&format!("{} ", child.id())),
        "the lock names the live run: {record:?}"
    );
    for extra in [&["--resume"][..], &[]] {
        let (code, err) = finish(&mut grainlaw_run(&scene, &out, extra));
        assert_eq!(code, Some(IO), "{extra:?} into a live run's folder: {err}");
        assert!(
            err.contains("in use by another grainlaw run") && err.contains(&child.id().to_string()),
            "{err}"
        );
    }
    assert!(child.try_wait().unwrap().is_none(), "the live run goes on");
    assert!(
        out.join(checkpoint::FILE).exists(),
        "its checkpoint is left alone"
    );
    std::thread::sleep(Duration::from_millis(150));
    child.kill().unwrap();
    assert_eq!(child.wait().unwrap().signal(), Some(9));
    assert!(lock.exists(), "a SIGKILL leaves the lock behind");
    let hash = checkpoint::scene_hash(&Scene::from_toml(SCENE).unwrap());
    let (saved, _) = checkpoint::read(&out.join(checkpoint::FILE), hash).unwrap();
    let Position::Preparation(progress) = saved.at else {
        panic!(
            "the checkpoint left is not in the preparation: {}",
            saved.at.describe()
        );
    };
    let prep_steps = summary(reference())["stages"][0]["steps"].as_u64().unwrap();
    assert!(
        progress.steps() > 0 && progress.steps() < prep_steps,
        "killed in the preparation: {} of {prep_steps} steps",
        progress.steps()
    );
    let (code, err) = finish(&mut grainlaw_run(&scene, &out, &["--resume"]));
    assert_eq!(code, Some(0), "the dead run's lock is taken over: {err}");
    assert!(
        err.contains("resuming from") && err.contains("in the preparation"),
        "{err}"
    );
    assert_same_as_reference(&out);
    assert!(!lock.exists(), "released at the end");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// No checkpoint, a checkpoint of another scene (another seed), a damaged one: each
/// refused with exit 2 and the reason; the checkpoint's own scene resumes (here into
/// the same unconverged preparation, exit 5: the continuation is deterministic).
#[test]
fn resume_refuses_a_missing_foreign_or_damaged_checkpoint() {
    let dir = fresh_dir("refused");
    // A preparation cut at 1 t_c: exit 5, and the checkpoint after it is kept.
    let unprepared = SCENE.replace("kinetic_ratio = 1e-3", "max_time = 1.0");
    let scene = write_scene(&dir, &unprepared);
    let out = dir.join("out");
    let (code, err) = finish(&mut grainlaw_run(&scene, &dir.join("empty"), &["--resume"]));
    assert_eq!(code, Some(BAD_INPUT), "{err}");
    assert!(err.contains("no checkpoint"), "{err}");
    let (code, err) = finish(&mut grainlaw_run(&scene, &out, &[]));
    assert_eq!(code, Some(UNPREPARED), "{err}");
    let path = out.join(checkpoint::FILE);
    assert!(path.exists(), "kept after a failure");
    let (code, err) = finish(&mut grainlaw_run(&scene, &out, &["--resume"]));
    assert_eq!(code, Some(UNPREPARED), "{err}");
    assert!(err.contains("resuming from"), "{err}");

    let foreign = dir.join("other");
    std::fs::create_dir_all(&foreign).unwrap();
    let other = write_scene(&foreign, &unprepared.replace("seed = 3", "seed = 4"));
    let (code, err) = finish(&mut grainlaw_run(&other, &out, &["--resume"]));
    assert_eq!(code, Some(BAD_INPUT), "{err}");
    assert!(err.contains("belongs to another scene"), "{err}");

    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let (code, err) = finish(&mut grainlaw_run(&scene, &out, &["--resume"]));
    assert_eq!(code, Some(BAD_INPUT), "{err}");
    assert!(err.contains("damaged"), "{err}");
    std::fs::write(&path, b"not a checkpoint").unwrap();
    let (code, err) = finish(&mut grainlaw_run(&scene, &out, &["--resume"]));
    assert_eq!(code, Some(BAD_INPUT), "{err}");
    assert!(err.contains("not a grainlaw checkpoint"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Three frictional states and a triaxial path from each: ~2 s on one core.
const SWEEP: &str = r#"seed = 3
[particles]
count = 100
[contact.tangential]
model = "coulomb"
friction = 0.5
[preparation]
friction = 0.0
[sweep]
pressures = [200, 400, 800]
[[sweep.path]]
name = "triaxial"
path = "triaxial"
rate = 4e-5
strain = 0.01
"#;

fn grainlaw_table(sweep: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainlaw"));
    cmd.arg("table")
        .arg(sweep)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--threads", "1"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    cmd
}

/// `grainlaw table` killed with SIGKILL during a path, once another has finished:
/// `--resume` takes the prepared states and exactly the finished paths from
/// `tasks/` (and says how many: none is run again), runs the path that was cut
/// from its start (its state) and the rest, and writes the table and the paths of the
/// sweep uninterrupted, byte for byte.
#[test]
fn table_killed_mid_sweep_resumes_with_what_it_finished() {
    let dir = fresh_dir("table");
    let sweep = dir.join("sweep.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let reference = dir.join("reference");
    let (code, err) = finish(&mut grainlaw_table(&sweep, &reference, &[]));
    assert_eq!(code, Some(0), "{err}");
    for kept in ["tasks", "plan.json"] {
        assert!(
            !reference.join(kept).exists(),
            "{kept} removed once written"
        );
    }

    let out = dir.join("out");
    let mut child = grainlaw_table(&sweep, &out, &[]).spawn().unwrap();
    let store = out.join("tasks");
    // The paths kept so far, each in its task's folder `tasks/INDEX/`.
    let kept_paths = || {
        std::fs::read_dir(&store).map_or(0, |tasks| {
            tasks
                .flatten()
                .filter_map(|t| std::fs::read_dir(t.path()).ok())
                .flat_map(|files| files.flatten())
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.starts_with("path_") && n.ends_with(".bin")
                })
                .count()
        })
    };
    let t0 = Instant::now();
    let path_done = || kept_paths() > 0;
    while !path_done() {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended first");
        assert!(
            t0.elapsed() < Duration::from_secs(40),
            "no path finished in 40 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    assert_eq!(child.wait().unwrap().signal(), Some(9));
    assert!(!out.join("table.csv").exists());
    // With one thread the paths run one after the other: the kill came during a path,
    // with at least one finished (kept whole: written under a temporary name, renamed).
    let kept = kept_paths();
    assert!((1..3).contains(&kept), "{kept} of 3 paths kept at the kill");

    let (code, err) = finish(&mut grainlaw_table(&sweep, &out, &["--resume"]));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("3 of 3 prepared states"), "{err}");
    let runs: usize = err
        .split(" of 3 probes and paths")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("how many paths were taken: {err}"));
    // Every kept path is taken (not run again); the one cut in its middle and those
    // not started are run from their prepared state.
    assert_eq!(runs, kept, "{err}");
    let mut files = vec!["table.csv".to_string(), "params.json".to_string()];
    for p in [200, 400, 800] {
        files.push(format!("paths/triaxial_p{p}.csv"));
    }
    for f in &files {
        let a = std::fs::read(out.join(f)).unwrap();
        let b = std::fs::read(reference.join(f)).unwrap();
        assert!(a == b, "{f} differs from the sweep uninterrupted");
    }
    assert!(!store.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The lock's record of a live run is `pid host start`: a second claim of a folder a
/// live run holds is refused, naming it; a record whose pid exists but started at
/// another time (the pid reused after the run died: a lock that would otherwise refuse
/// until that unrelated process ends) and a record of a killed process not yet reaped
/// (a zombie) are taken over.
#[test]
fn a_stale_lock_of_a_reused_pid_or_a_zombie_is_taken_over() {
    use grainlaw::cli::outdir::{OutDir, LOCK};
    let dir = fresh_dir("lock");
    let lock = dir.join(LOCK);
    let (held, _) = OutDir::claim(&dir, &[]).unwrap();
    let record = std::fs::read_to_string(&lock).unwrap();
    let fields: Vec<&str> = record.split_whitespace().collect();
    assert_eq!(fields.len(), 3, "pid host start: {record:?}");
    assert_eq!(fields[0], std::process::id().to_string());
    let err = OutDir::claim(&dir, &[]).unwrap_err();
    assert!(
        err.message.contains("in use by another grainlaw run"),
        "{}",
        err.message
    );
    drop(held);
    assert!(!lock.exists(), "released when dropped");

    // This (live) process's pid, with a start time it does not have.
    std::fs::write(&lock, format!("{} {} 1", fields[0], fields[1])).unwrap();
    let (claim, _) = OutDir::claim(&dir, &[]).expect("a reused pid's lock is taken over");
    drop(claim);

    // A child that has exited and is not waited for stays a zombie.
    let mut child = Command::new("true").spawn().unwrap();
    let stat = format!("/proc/{}/stat", child.id());
    let t0 = Instant::now();
    while !std::fs::read_to_string(&stat).is_ok_and(|s| s.contains(") Z ")) {
        assert!(t0.elapsed() < Duration::from_secs(10), "no zombie");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::fs::write(&lock, format!("{} {}", child.id(), fields[1])).unwrap();
    let (claim, _) = OutDir::claim(&dir, &[]).expect("a zombie's lock is taken over");
    drop(claim);
    child.wait().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}
