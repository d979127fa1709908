//! Issue 15, "Nothing silent, nothing lost": each case found by trying grainlaw as a new
//! user would, as a test that failed on the code before its fix. Every refusal names
//! what is wrong; every failure exits non-zero with the code of its kind (README, "Exit
//! codes"); interrupted and failed runs keep what they reached.

mod common;
use common::fresh_dir;

use grainlaw::analysis::fit::{fit, FitError, Model};
use grainlaw::scene::Scene;
use grainlaw_cg::lammps::{self, DumpFormat};
use grainlaw_rve::packing::Packing;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The exit codes of README "Exit codes".
const BAD_INPUT: i32 = 2;
const INTERRUPTED: i32 = 3;
const NUMERICAL: i32 = 4;
const UNPREPARED: i32 = 5;
const IO: i32 = 6;

/// `grainlaw run DIR/scene.toml --out OUT --quiet` with `scene` written in a fresh DIR.
fn run_into(name: &str, scene: &str, out: Option<&Path>) -> (PathBuf, Command) {
    let dir = fresh_dir(name);
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    let out = out.map_or(dir.join("out"), Path::to_path_buf);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainlaw"));
    cmd.arg("run")
        .arg(dir.join("scene.toml"))
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .arg("--threads")
        .arg("1");
    (dir, cmd)
}

/// Exit code and stderr of a finished command.
fn outcome(cmd: &mut Command) -> (Option<i32>, String) {
    let o = cmd.output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// A quick scene: 100 spheres, loose kinetic criterion, one short triaxial stage.
const QUICK: &str = "[particles]\ncount = 100\n[preparation]\npressure = 100.0\n\
                     kinetic_ratio = 1e-3\n";
const SHORT_STAGE: &str = "[[stage]]\npath = \"triaxial\"\nrate = 1e-4\nstrain = 0.002\n";

// ---- case 1 -----------------------------------------------------------------------

/// A custom stage with all six components stress-controlled has no driving strain, so
/// a `strain` end never comes (it ran until the million-t_c cap): refused up front,
/// naming the field and saying how to end such a stage.
#[test]
fn custom_stage_with_nothing_driven_and_a_strain_end_is_refused() {
    let scene = "[[stage]]\npath = \"custom\"\nstrain = 0.01\n\
                 control.xx = { stress = -100.0 }\ncontrol.yy = { stress = -100.0 }\n\
                 control.zz = { stress = -100.0 }\ncontrol.yz = { stress = 0.0 }\n\
                 control.xz = { stress = 0.0 }\ncontrol.xy = { stress = 0.0 }\n";
    let err = Scene::from_toml(scene).unwrap_err();
    assert!(err.contains("stage[0].strain"), "{err}");
    assert!(
        err.contains("non-zero rate") && err.contains("time or until"),
        "{err}"
    );
    // The same stage ended by time is a valid stress-controlled hold.
    let by_time = scene.replace("strain = 0.01", "time = 1.0");
    let ok = Scene::from_toml(&by_time);
    assert!(ok.is_ok(), "{ok:?}");
}

// ---- case 3 -----------------------------------------------------------------------

/// A preparation cut off by its step cap (max_time of 1 t_c, far too short to jam)
/// used to report `"equilibrium"` and run the test on a gas with exit 0. Now the end
/// says what happened, the stages are not run, and the exit code is its own.
#[test]
fn unconverged_preparation_is_named_and_stops_the_run() {
    let scene = format!(
        "[particles]\ncount = 100\n[preparation]\npressure = 100.0\nmax_time = 1.0\n{SHORT_STAGE}"
    );
    let (dir, mut cmd) = run_into("unprepared", &scene, None);
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(UNPREPARED), "{err}");
    assert!(err.contains("allow_unconverged"), "{err}");
    let s = summary(&dir.join("out"));
    let stages = s["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 1, "only the preparation: {stages:?}");
    let end = stages[0]["end"].as_str().unwrap();
    assert!(end.starts_with("not jammed (p below target"), "{end}");
    assert!(end.contains("step cap"), "{end}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// With `preparation.allow_unconverged = true` the scene takes the unprepared sample
/// knowingly: the stages run, exit 0, and the preparation's end still says why.
#[test]
fn allow_unconverged_runs_the_stages_on_purpose() {
    let scene = format!(
        "[particles]\ncount = 100\n[preparation]\npressure = 100.0\nmax_time = 1.0\n\
         allow_unconverged = true\n{SHORT_STAGE}"
    );
    let (dir, mut cmd) = run_into("allow_unprepared", &scene, None);
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(0), "{err}");
    let s = summary(&dir.join("out"));
    let stages = s["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 2);
    assert_ne!(stages[0]["end"], "equilibrium");
    assert!(err.contains("without static equilibrium"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- case 7 -----------------------------------------------------------------------

/// SIGTERM (what `timeout` and Slurm send) used to kill the run and lose it. Sent
/// during a long preparation, it now ends the run like Ctrl-C: exit code 3, the outputs
/// written, `"interrupted": true`, and the preparation's end is `interrupted`.
#[test]
fn sigterm_keeps_the_outputs_and_exits_interrupted() {
    // A compression at 1e-6/t_c cannot jam for ~1e6 steps: only the signal ends it.
    let scene = format!(
        "[particles]\ncount = 100\n[preparation]\npressure = 100.0\nrate = 1e-6\n{SHORT_STAGE}"
    );
    let (dir, mut cmd) = run_into("sigterm", &scene, None);
    let out = dir.join("out");
    let child = cmd.stderr(std::process::Stdio::piped()).spawn().unwrap();
    // The lock file appears once the handler is installed and the run has started.
    let t0 = std::time::Instant::now();
    while !out.join(grainlaw::cli::outdir::LOCK).exists() {
        assert!(t0.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(INTERRUPTED), "{err}");
    let s = summary(&out);
    assert_eq!(s["interrupted"], serde_json::Value::Bool(true));
    let end = s["stages"][0]["end"].as_str().unwrap();
    assert!(end.starts_with("interrupted ("), "{end}");
    assert!(out.join("series.csv").exists() && out.join("prepared.data").exists());
    assert!(
        !out.join(grainlaw::cli::outdir::LOCK).exists(),
        "the lock is released"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- cases 7 and 8: the output folder ------------------------------------------------

/// A kill -9 during the final writes leaves `.NAME.partial` temporaries, and an earlier
/// run leaves files this run would not rewrite (a `vtk/` folder); both used to stay
/// beside the new outputs. A run now removes them when it starts and says so.
#[test]
fn a_run_clears_stale_temporaries_and_an_earlier_runs_files() {
    let (dir, mut cmd) = run_into("stale", &format!("{QUICK}{SHORT_STAGE}"), None);
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("vtk")).unwrap();
    std::fs::write(out.join("vtk/particles_000000.vtk"), "old").unwrap();
    std::fs::write(out.join(".series.nc.partial"), "half").unwrap();
    std::fs::write(out.join("notes.txt"), "the user's own").unwrap();
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(0), "{err}");
    assert!(!out.join(".series.nc.partial").exists());
    assert!(
        !out.join("vtk").exists(),
        "vtk_per_stage = 0: the old frames go"
    );
    assert!(
        out.join("notes.txt").exists(),
        "files grainlaw does not write stay"
    );
    assert!(err.contains("removed 2 file(s) of an earlier run"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A second run into a folder that a live run holds is refused before it simulates,
/// with the I/O exit code and the lock named; a dead run's lock (a pid that does not
/// exist) is taken over.
#[test]
fn a_second_run_into_a_busy_folder_is_refused() {
    let (dir, mut cmd) = run_into("busy", &format!("{QUICK}{SHORT_STAGE}"), None);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let lock = out.join(grainlaw::cli::outdir::LOCK);
    // This test process stands in for the live run.
    std::fs::write(&lock, format!("{} {}", std::process::id(), host.trim())).unwrap();
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(IO), "{err}");
    assert!(err.contains("in use by another grainlaw run"), "{err}");
    assert!(!out.join("summary.json").exists(), "nothing simulated");
    std::fs::write(&lock, format!("4000000000 {}", host.trim())).unwrap();
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(0), "a dead run's lock is taken over: {err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- case 6 -----------------------------------------------------------------------

/// An `--out` that cannot be written (here /proc/self, unwritable even for root) used
/// to fail only after the preparation, blaming the scene file. It now fails before the
/// first step, with the I/O exit code and the output path named.
#[test]
fn an_unwritable_out_fails_before_the_run_naming_the_path() {
    let (dir, mut cmd) = run_into(
        "readonly",
        &format!("{QUICK}{SHORT_STAGE}"),
        Some(Path::new("/proc/self")),
    );
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(IO), "{err}");
    assert!(err.contains("--out /proc/self: not writable"), "{err}");
    // Same for a sweep: refused before any state is prepared.
    let sweep = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fem/small_sweep.toml");
    let (code, err) = outcome(Command::new(env!("CARGO_BIN_EXE_grainlaw")).args([
        "table",
        sweep,
        "--out",
        "/proc/self",
        "--quiet",
    ]));
    assert_eq!(code, Some(IO), "{err}");
    assert!(err.contains("--out /proc/self: not writable"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- case 10 ----------------------------------------------------------------------

/// `collide --radius 0` used to say "invalid damping" (the overdamped check ran on a
/// zero mass first); it names the radius now, for each way of giving the law.
#[test]
fn collide_with_a_zero_radius_names_the_radius() {
    for law in [
        &["--stiffness", "1e5"][..],
        &["--contact-time", "1e-3", "--restitution", "0.5"][..],
        &["--normal", "hertz", "--youngs", "1e7"][..],
    ] {
        let (code, err) = outcome(
            Command::new(env!("CARGO_BIN_EXE_grainlaw"))
                .arg("collide")
                .args(law)
                .args(["--radius", "0"]),
        );
        assert_eq!(code, Some(BAD_INPUT), "{law:?}: {err}");
        assert!(
            err.contains("invalid radius: 0") && err.contains("> 0"),
            "{law:?}: {err}"
        );
    }
}

/// A stage that crushes the cell (oedometric strain 100) used to say "cell too small …
/// use more particles" and leave the stage out of the summary. The message now names
/// the stage and its strain, exits with the numerical-failure code, and the summary
/// lists the failed stage.
#[test]
fn a_failing_stage_is_named_with_its_strain_and_kept_in_the_summary() {
    let scene = format!(
        "{QUICK}[[stage]]\nname = \"crush\"\npath = \"oedometric\"\nrate = 1e-2\nstrain = 100.0\n"
    );
    let (dir, mut cmd) = run_into("crush", &scene, None);
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(NUMERICAL), "{err}");
    assert!(
        err.contains("crush (Oedometric, rate = 1e-2, strain = 100)"),
        "{err}"
    );
    assert!(!err.contains("use more particles"), "{err}");
    let s = summary(&dir.join("out"));
    let last = &s["stages"][1];
    assert_eq!(last["name"], "crush");
    assert!(
        last["end"].as_str().unwrap().starts_with("failed: "),
        "{last}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The same for a preparation to p = 1e30: the message names the preparation and its
/// pressure, and the summary has the failed preparation.
#[test]
fn an_impossible_preparation_names_its_pressure() {
    let scene = format!(
        "[particles]\ncount = 100\n[preparation]\npressure = 1e30\nrate = 0.1\n{SHORT_STAGE}"
    );
    let (dir, mut cmd) = run_into("p1e30", &scene, None);
    let (code, err) = outcome(&mut cmd);
    assert_eq!(code, Some(NUMERICAL), "{err}");
    assert!(err.contains("preparation (pressure = 1e30)"), "{err}");
    let s = summary(&dir.join("out"));
    assert!(s["stages"][0]["end"]
        .as_str()
        .unwrap()
        .starts_with("failed: "));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `control.xx = { rate = …, stress = … }` used to be refused with serde's "wanted
/// exactly 1 element"; the message now says what to give.
#[test]
fn a_rate_and_a_stress_on_one_component_are_refused_plainly() {
    let scene = "[[stage]]\npath = \"custom\"\nstrain = 0.01\n\
                 control.zz = { rate = -1e-5, stress = -100.0 }\n";
    let err = Scene::from_toml(scene).unwrap_err();
    assert!(err.contains("stage[0].control.zz"), "{err}");
    assert!(err.contains("give either rate or stress"), "{err}");
}

/// `grainlaw fit` on a column with a text cell used to say "empty"; it now names the
/// column, the data row and the text, with the bad-input exit code.
#[test]
fn fit_names_a_text_cell() {
    let dir = fresh_dir("fit_text");
    let mut csv = String::from("x,y\n");
    for k in 0..10 {
        let y = if k == 6 {
            "abc".to_string()
        } else {
            format!("{}", k * k)
        };
        csv += &format!("{k},{y}\n");
    }
    std::fs::write(dir.join("t.csv"), csv).unwrap();
    let (code, err) = outcome(Command::new(env!("CARGO_BIN_EXE_grainlaw")).args([
        "fit",
        dir.join("t.csv").to_str().unwrap(),
        "--model",
        "linear",
        "--x",
        "x",
        "--y",
        "y",
    ]));
    assert_eq!(code, Some(BAD_INPUT), "{err}");
    assert!(
        err.contains("column `y`, data row 7: `abc` is not a number"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- case 11 ----------------------------------------------------------------------

/// A scene without `[[stage]]` used to run a default triaxial stage of 500 000 steps,
/// while `stage = []` was refused. One rule now: both refused, with a minimal stage.
#[test]
fn a_scene_without_stages_is_refused_with_a_minimal_stage() {
    for scene in ["[particles]\ncount = 100\n", "stage = []\n"] {
        let err = Scene::from_toml(scene).unwrap_err();
        assert!(err.contains("no [[stage]]"), "{scene}: {err}");
        assert!(err.contains("[[stage]]\npath = \"triaxial\""), "{err}");
    }
}

// ---- case 9 -----------------------------------------------------------------------

/// A constant y leaves the saturation length x0 free; the fit used to report it as
/// ±0. It is now refused as undetermined, naming the parameter.
#[test]
fn a_parameter_the_data_cannot_determine_is_refused() {
    let xs: Vec<f64> = (0..20).map(|k| k as f64 * 0.01).collect();
    let ys = vec![0.4; 20];
    match fit(Model::Saturation, &xs, &ys, None) {
        Err(FitError::Undetermined(m)) => assert!(m.contains("x0"), "{m}"),
        other => panic!("expected undetermined x0, got {other:?}"),
    }
}

/// Models are checked on their domain: a power law on negative x (x^n is not real)
/// and the jamming law on a negative "volume fraction" are refused with the point and
/// the valid range, instead of φ_c = −0.34 or n = −0 ± 0.
#[test]
fn models_are_refused_outside_their_domain() {
    let xs: Vec<f64> = (1..=20).map(|k| -(k as f64)).collect();
    let ys: Vec<f64> = (1..=20).map(|k| k as f64 * 0.5).collect();
    for (model, valid) in [
        (Model::PowerLaw, "x > 0"),
        (Model::JammingPressure, "0 < x <= 1"),
    ] {
        match fit(model, &xs, &ys, None) {
            Err(FitError::Data(m)) => {
                assert!(m.contains("point 1") && m.contains(valid), "{m}")
            }
            Err(other) => panic!("{model:?}: expected a domain error, got {other:?}"),
            Ok(f) => panic!("{model:?}: expected a domain error, got {f:?}"),
        }
    }
}

// ---- case 4 -----------------------------------------------------------------------

/// An atoms dump of three atoms in a 10³ box; `rows` replaces the atom rows.
fn atoms_dump(rows: &str, bounds: &str) -> String {
    format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n{bounds}\
         ITEM: ATOMS id x y z radius mass vx vy vz\n{rows}"
    )
}

const BOX: &str = "0 10\n0 10\n0 10\n";
const ROWS: &str = "1 1 1 1 0.5 1 0 0 0\n2 2 1 1 0.5 1 0 0 0\n3 5 5 5 0.5 1 0 0 0\n";

fn pairs_dump(rows: &str) -> String {
    let n = rows.lines().count();
    format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n{n}\nITEM: BOX BOUNDS pp pp pp\n{BOX}\
         ITEM: ENTRIES c_p[1] c_p[2] c_f[1] c_f[2] c_f[3] c_f[4] c_f[5] c_f[6]\n{rows}"
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// NaN or inf in positions or forces used to become NaN tensors with exit 0; a
/// self-pair `1 1` counted as a contact; a repeated atom id was reported as a missing
/// one; a singular box in the atoms dump was blamed on the pairs dump. Each is now
/// refused with the file, the line and the atom or pair.
#[test]
fn dump_readers_refuse_non_finite_self_pairs_duplicates_and_singular_boxes() {
    let dir = fresh_dir("dumps");
    let roles = DumpFormat::Lammps.default_roles();
    let nan_x = ROWS.replace("2 2 1 1", "2 nan 1 1");
    let path = write(&dir, "nan.dump", &atoms_dump(&nan_x, BOX));
    let e = lammps::read_atoms(&path).unwrap_err().to_string();
    assert!(
        e.contains("nan.dump:11:") && e.contains("atom 2: position"),
        "{e}"
    );

    let dup = ROWS.replace("3 5 5 5", "2 5 5 5");
    let path = write(&dir, "dup.dump", &atoms_dump(&dup, BOX));
    let e = lammps::read_atoms(&path).unwrap_err().to_string();
    assert!(
        e.contains("dup.dump:12:") && e.contains("atom id 2 appears twice"),
        "{e}"
    );

    let path = write(&dir, "flat.dump", &atoms_dump(ROWS, "0 10\n0 10\n3 3\n"));
    let e = lammps::read_atoms(&path).unwrap_err().to_string();
    assert!(e.contains("flat.dump:5:") && e.contains("singular"), "{e}");

    let path = write(&dir, "inf.pairs", &pairs_dump("1 2 inf 0 0 0 0 0\n"));
    let e = lammps::read_pairs(&path, &roles).unwrap_err().to_string();
    assert!(
        e.contains("inf.pairs:10:") && e.contains("pair 1 2: force"),
        "{e}"
    );

    let path = write(&dir, "self.pairs", &pairs_dump("1 1 1 0 0 0 0 0\n"));
    let e = lammps::read_pairs(&path, &roles).unwrap_err().to_string();
    assert!(e.contains("self.pairs:10:") && e.contains("itself"), "{e}");

    // The CLI exits non-zero with the bad-input code and writes no tensors.
    let atoms = write(&dir, "nan2.dump", &atoms_dump(&nan_x, BOX));
    let pairs = write(&dir, "ok.pairs", &pairs_dump("1 2 1 0 0 0 0 0\n"));
    let out = dir.join("out");
    let (code, err) = outcome(Command::new(env!("CARGO_BIN_EXE_grainlaw")).args([
        "cg",
        "--atoms",
        atoms.to_str().unwrap(),
        "--contacts",
        pairs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    assert_eq!(code, Some(BAD_INPUT), "{err}");
    assert!(!out.join("tensors.csv").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- case 5 -----------------------------------------------------------------------

/// A data file of `n` spheres with velocities, as `grainlaw run` saves it.
fn data_file(n: usize) -> String {
    let mut p = grainlaw_rve::Particles::default();
    for k in 0..n {
        let x = nalgebra::Vector3::new(1.0 + 2.0 * k as f64, 5.0, 5.0);
        p.push(x, 0.5, 1.0);
    }
    let cell = grainlaw_rve::Cell::orthogonal(2.0 * n as f64 + 2.0, 10.0, 10.0).unwrap();
    Packing { particles: p, cell }.to_lammps_data()
}

/// A `preparation.load` file cut short (10 of 50 velocity rows, the last cut mid-line)
/// used to be accepted with the missing velocities zero. It is refused with the file,
/// the line and what is missing; so are fewer whole rows than atoms.
#[test]
fn a_truncated_data_file_is_refused_with_the_line() {
    let dir = fresh_dir("truncated");
    let text = data_file(50);
    let start = text.find("Velocities").unwrap();
    let lines: Vec<&str> = text[start..].lines().collect();
    // "Velocities", a blank line, then 9 whole rows and half of the tenth.
    let keep: String = lines[..11].iter().map(|l| format!("{l}\n")).collect();
    let half = &lines[11][..lines[11].len() / 2];
    let cut = format!("{}{keep}{half}", &text[..start]);
    let path = write(&dir, "cut.data", &cut);
    let e = Packing::read_lammps_data(&path).unwrap_err();
    let line = cut.lines().count();
    assert!(
        e.contains("cut.data") && e.contains(&format!("line {line}:")),
        "{e}"
    );
    assert!(e.contains("cut mid-line"), "{e}");

    let whole = format!("{}{keep}", &text[..start]);
    let path = write(&dir, "short.data", &whole);
    let e = Packing::read_lammps_data(&path).unwrap_err();
    assert!(
        e.contains("short.data") && e.contains("9 rows for 50 atoms"),
        "{e}"
    );
    assert!(
        Packing::parse_lammps_data(&text).is_ok(),
        "the whole file reads"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- the engine's non-finite guard --------------------------------------------------

/// A NaN velocity used to spread silently: the rebuild criterion's max dropped NaN, so
/// the run went on with NaN particles. The step where the position turns non-finite
/// now stops the run, naming the particle's id, the step and the likely cause.
#[test]
fn a_non_finite_velocity_stops_the_engine_naming_the_particle() {
    use grainlaw_rve::contact::{Composite, LinearSpringDashpot};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/packings/pack_N1000.data.gz");
    let pack = Packing::read_lammps_data(&path).unwrap();
    let law = Composite::normal_only(LinearSpringDashpot {
        k: 1e5,
        gamma: 0.0,
        gamma_per_mass: 0.0,
    });
    let mut sys = grainlaw_rve::System::new(
        pack.particles,
        pack.cell,
        law,
        grainlaw_rve::Options::default(),
    )
    .unwrap();
    sys.run(5).unwrap();
    let k = 17;
    let id = sys.particles.id[k];
    sys.particles.v[k].x = f64::NAN;
    let err = sys.run(100).unwrap_err().to_string();
    assert!(err.contains("at step 5"), "stopped at the very step: {err}");
    assert!(err.contains(&format!("particle id {id} ")), "{err}");
    assert!(err.contains("time step too large"), "{err}");
}

// ---- case 2 -----------------------------------------------------------------------

/// A custom stage holding σ_xx = σ_yy = σ_zz = −100 while shearing at L_xy = 1e-3/t_c
/// (I ≈ 1e-2, far from quasi-static) used to drift to −634/−538/−514 with only the
/// inertial-number warning. Each stress-controlled component's tracking error (the
/// largest |σ − σ*|/max(|σ*|, p) after the first tenth of the stage) is now in the
/// summary, with a warning above 1 %; sheared 20× slower the servo holds within it.
#[test]
fn a_missed_stress_target_is_reported_and_warned() {
    let scene = |rate: f64, strain: f64| {
        format!(
            r#"
seed = 5
[particles]
count = 300
[preparation]
pressure = 100.0
[[stage]]
path = "custom"
rate = {rate}
strain = {strain}
control.xx = {{ stress = -100.0 }}
control.yy = {{ stress = -100.0 }}
control.zz = {{ stress = -100.0 }}
control.xy = {{ rate = {rate} }}
[output]
plot = false
parquet = false
netcdf = false
"#
        )
    };
    let tracking = |name: &str, rate: f64, strain: f64| {
        let (dir, mut cmd) = run_into(name, &scene(rate, strain), None);
        let (code, err) = outcome(&mut cmd);
        assert_eq!(code, Some(0), "{err}");
        let s = summary(&dir.join("out"));
        let e = s["stages"][1]["stress_tracking_error"].clone();
        let warned = s["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("missed its target"));
        std::fs::remove_dir_all(&dir).unwrap();
        let worst = ["xx", "yy", "zz"]
            .iter()
            .map(|c| e[*c].as_f64().expect("each held component is reported"))
            .fold(0.0, f64::max);
        (worst, warned)
    };
    let (fast, warned) = tracking("track_fast", 1e-3, 0.05);
    assert!(
        fast > 0.1 && warned,
        "fast shear misses by {fast}, warned {warned}"
    );
    let (slow, warned) = tracking("track_slow", 5e-5, 0.01);
    assert!(
        slow < 0.01 && !warned,
        "slow shear holds within 1 %: {slow}"
    );
}
