//! The `grainlaw` binary end to end.

use std::process::Command;

fn grainlaw(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_grainlaw"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A fresh folder `grainlaw_cli_NAME_PID` in the system's temporary folder.
fn fresh_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("grainlaw_cli_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `grainlaw run` of the scene `text` written into a fresh folder: the folder, and the
/// command (quiet, output in FOLDER/out) ready to run.
fn run_command(name: &str, text: &str) -> (std::path::PathBuf, Command) {
    let dir = fresh_dir(name);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainlaw"));
    cmd.arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--quiet");
    (dir, cmd)
}

/// `collide --json` prints one object `{"measured": {...}, "analytic": {...}}` with the
/// documented keys; the canonical linear case (contact_laws.md) reads back its t_c.
#[test]
fn collide_json_has_measured_and_analytic_objects() {
    let out = grainlaw(&[
        "collide",
        "--normal",
        "linear",
        "--contact-time",
        "1e-3",
        "--restitution",
        "0.8",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for side in ["measured", "analytic"] {
        for key in [
            "contact_duration",
            "restitution",
            "max_overlap",
            "tangential_restitution",
        ] {
            assert!(v[side].get(key).is_some(), "{side}.{key} missing in {v}");
        }
    }
    let t_c = v["measured"]["contact_duration"].as_f64().unwrap();
    assert!((t_c - 1e-3).abs() < 1e-6, "t_c = {t_c}");
    assert!(v["analytic"]["tangential_restitution"].is_null());
}

#[test]
fn collide_table_and_clear_errors() {
    let out = grainlaw(&["collide", "--normal", "hertz", "--youngs", "2e5"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("contact_duration") && text.contains("rel. err"),
        "{text}"
    );
    let out = grainlaw(&["collide", "--normal", "hertz"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("youngs"), "{err}");
}

/// `grainlaw cg` on the LAMMPS dumps writes tensors.csv with the documented columns
/// (one row per timestep) and fields.nc with dimensions (time, x, y, z) and units.
/// The CSV's contact stress equals the library's (same code path; the physics is in
/// tests/coarse_graining.rs).
#[test]
fn cg_writes_tensors_and_fields() {
    let dir = fresh_dir("cg");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/data/lammps/cg");
    let out = grainlaw(&[
        "cg",
        "--atoms",
        &format!("{data}/atoms_frictional.dump.gz"),
        "--contacts",
        &format!("{data}/pairs_frictional.dump.gz"),
        "--out",
        dir.to_str().unwrap(),
        "--field",
        "lucy:3",
        "--grid",
        "4,4,4",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("tensors.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut expected = vec!["timestep", "time"];
    let comps = ["xx", "yy", "zz", "yz", "xz", "xy"];
    let names: Vec<String> = ["stress", "stress_contact", "stress_kinetic"]
        .iter()
        .flat_map(|p| comps.iter().map(move |c| format!("{p}_{c}")))
        .collect();
    expected.extend(names.iter().map(String::as_str));
    expected.extend(["p", "q", "phi", "coordination", "coordination_corrected"]);
    let fabric: Vec<String> = comps.iter().map(|c| format!("fabric_{c}")).collect();
    expected.extend(fabric.iter().map(String::as_str));
    expected.push("anisotropy");
    assert_eq!(&header[..expected.len()], &expected[..]);
    assert_eq!(lines.count(), 3, "steps 0, 500, 1000");
    let nc = std::process::Command::new("ncdump")
        .args(["-h", dir.join("fields.nc").to_str().unwrap()])
        .output();
    if let Ok(nc) = nc {
        let h = String::from_utf8_lossy(&nc.stdout);
        assert!(h.contains("density(time, x, y, z)"), "{h}");
        assert!(h.contains("stress_contact_xy:units = \"Pa\""), "{h}");
        assert!(h.contains("kernel = \"lucy\""), "{h}");
    }
    assert!(dir.join("fields.nc").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Unknown column roles and bad kernels are refused with the flag and the valid values,
/// before anything is written.
#[test]
fn cg_refuses_bad_columns_and_kernels() {
    let dir = fresh_dir("cg_bad");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/data/lammps/cg");
    let atoms = format!("{data}/atoms_frictional.dump.gz");
    let pairs = format!("{data}/pairs_frictional.dump.gz");
    let base = [
        "cg",
        "--atoms",
        &atoms,
        "--contacts",
        &pairs,
        "--out",
        dir.to_str().unwrap(),
    ];
    let run = |extra: &[&str]| {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        grainlaw(&args)
    };
    let out = run(&["--contact-columns", "id1,id2,fx,fy,fz,torque"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("torque") && err.contains("valid"), "{err}");
    let out = run(&["--contact-columns", "id1,id2,fx,fy,fz"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("8 columns") && err.contains("5 roles"),
        "{err}"
    );
    let out = run(&["--field", "gauss:-1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("width") && err.contains("> 0"), "{err}");
    assert!(
        !dir.join("tensors.csv").exists(),
        "nothing is written on error"
    );
}

/// `grainlaw run` writes the documented files: series as CSV/Parquet/NetCDF (a `time`
/// dimension, units, the scene as an attribute), summary.json, prepared.data, VTK and
/// the plot; every series column is documented in the README.
#[test]
fn run_writes_series_summary_vtk_and_plot() {
    let (dir, mut cmd) = run_command(
        "run",
        "[particles]\ncount = 150\n[preparation]\npressure = 100.0\nkinetic_ratio = 1e-3\n\
         [[stage]]\npath = \"triaxial\"\nrate = 1e-4\nstrain = 0.005\n\
         [output]\nrows_per_stage = 20\nvtk_per_stage = 2\n",
    );
    let out = dir.join("out");
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "series.csv",
        "series.parquet",
        "series.nc",
        "summary.json",
        "prepared.data",
        "plot.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let vtk = std::fs::read_dir(out.join("vtk")).unwrap().count();
    assert!(vtk >= 2, "{vtk} VTK files");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "scene",
        "dt",
        "contact_time",
        "steps",
        "wall_time",
        "particle_steps_per_second",
        "warnings",
    ] {
        assert!(summary.get(key).is_some(), "summary.{key} missing");
    }
    let csv = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    for name in &header {
        let documented = readme.contains(&format!("`{name}`"))
            || ["strain", "stress", "fabric"]
                .iter()
                .any(|p| name.starts_with(p) && readme.contains(&format!("`{p}_xx … {p}_xy`")));
        assert!(documented, "column {name} is not documented in the README");
    }
    if let Ok(nc) = Command::new("ncdump")
        .args(["-h", out.join("series.nc").to_str().unwrap()])
        .output()
    {
        let h = String::from_utf8_lossy(&nc.stdout);
        assert!(h.contains("dimensions:\n\ttime = "), "{h}");
        assert!(h.contains("stress_xx:units = \"Pa\""), "{h}");
        assert!(h.contains(":scene = "), "{h}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ctrl-C (SIGINT) ends the run at the next step: the process exits cleanly and the
/// outputs reached so far are written, with `"interrupted": true` in the summary.
#[test]
fn ctrl_c_stops_cleanly_and_keeps_the_outputs() {
    // A stage far too long to finish: only the interrupt ends it.
    let (dir, mut cmd) = run_command(
        "int",
        "[particles]\ncount = 150\n[preparation]\npressure = 100.0\nkinetic_ratio = 1e-3\n\
         [[stage]]\npath = \"simple_shear\"\nrate = 1e-5\nstrain = 100.0\n\
         [output]\nrows_per_stage = 100000\n",
    );
    let out = dir.join("out");
    let child = cmd.stderr(std::process::Stdio::piped()).spawn().unwrap();
    // Wait until the preparation is saved (the stage is running), then interrupt.
    let t0 = std::time::Instant::now();
    while !out.join("prepared.data").exists() {
        assert!(
            t0.elapsed().as_secs() < 120,
            "the preparation did not finish"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["interrupted"], serde_json::Value::Bool(true));
    let rows = std::fs::read_to_string(out.join("series.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(
        rows >= 3,
        "header, the prepared row and the interrupted one: {rows}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `grainlaw fit` reads a CSV by column names and recovers a saturation law from
/// noise-free data generated by it (1e-8, issue 5 item 2; the fitting itself is tested
/// in src/fit.rs); a missing column is named with the ones available.
#[test]
fn fit_reads_columns_and_recovers_a_law() {
    let dir = fresh_dir("fit");
    let csv = dir.join("series.csv");
    let mut text = String::from("stage,strain,q_over_p\n");
    for k in 0..50 {
        let x = 0.004 * k as f64;
        let y = 0.9 - (0.9 - 0.1) * (-x / 0.03f64).exp();
        text.push_str(&format!("1,{x},{y}\n"));
    }
    std::fs::write(&csv, text).unwrap();
    let c = csv.to_str().unwrap();
    let o = grainlaw(&[
        "fit",
        c,
        "--model",
        "saturation",
        "--x",
        "strain",
        "--y",
        "q_over_p",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let p: Vec<f64> = v["params"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (got, want) in p.iter().zip([0.1, 0.9, 0.03]) {
        assert!(((got - want) / want).abs() < 1e-8, "{got} vs {want}");
    }
    let o = grainlaw(&[
        "fit",
        c,
        "--model",
        "saturation",
        "--x",
        "strain",
        "--y",
        "q",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("no column `q`") && err.contains("q_over_p"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
