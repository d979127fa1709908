//! The `grainlaw` binary end to end.

mod common;
use common::{fresh_dir, grainlaw};

use std::process::Command;

/// `grainlaw SUBCOMMAND FILE --out FOLDER/out --quiet` with `text` written to
/// FOLDER/FILE in a fresh folder: the folder, and the command ready to run.
fn command(subcommand: &str, file: &str, name: &str, text: &str) -> (std::path::PathBuf, Command) {
    let dir = fresh_dir(name);
    let input = dir.join(file);
    std::fs::write(&input, text).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainlaw"));
    cmd.arg(subcommand)
        .arg(&input)
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--quiet");
    (dir, cmd)
}

/// `grainlaw run` of the scene `text`.
fn run_command(name: &str, text: &str) -> (std::path::PathBuf, Command) {
    command("run", "scene.toml", name, text)
}

/// `collide --json` prints one object `{"measured": {...}, "analytic": {...}}` with the
/// documented keys; the canonical linear case (MercuryDPM's t_c, e parameterisation) reads back its t_c.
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
        "units = \"SI\"\n[particles]\ncount = 150\n[preparation]\npressure = 100.0\n\
         kinetic_ratio = 1e-3\n[[stage]]\npath = \"triaxial\"\nrate = 1e-4\nstrain = 0.005\n\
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

/// Ctrl-C (SIGINT) ends the run at the next step: the outputs reached so far are
/// written, with `"interrupted": true` in the summary, and the process exits with the
/// interrupted code 3 (README, "Exit codes"), so a script can tell it from success.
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
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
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

/// A small frictional sweep: 120 spheres at four pressures, probes, a short triaxial
/// and an elastic oedometric path.
const SMALL_SWEEP: &str = r#"
seed = 3
[particles]
count = 120
[contact.tangential]
model = "coulomb"
friction = 0.5
[preparation]
friction = 0.0
[sweep]
pressures = [200, 400, 800, 1600]
[sweep.probe]
ramp_time = 40
[[sweep.path]]
name = "triaxial"
path = "triaxial"
rate = 4e-5
strain = 0.01
[[sweep.path]]
name = "oedometric"
path = "oedometric"
rate = 2e-5
strain = 2e-3
until = "q/p >= 0.3"
"#;

/// `grainlaw table` of the sweep `text`.
fn table_command(name: &str, text: &str) -> (std::path::PathBuf, Command) {
    command("table", "sweep.toml", name, text)
}

/// `grainlaw table` writes its four outputs and the path tables (issue 5, item 3):
/// table.csv with a row per state; paths/*.csv in the columns of `grainlaw run`;
/// table.nc with the dimensions `state` and `strain` and units on every variable;
/// params.json with the fits, each with uncertainties; report.png.
/// Physics asserted on the frictional tangents, where the shear block is well above
/// its noise: isotropic within 15 % (|D − D_iso|/|D|; 1/√N_contacts ≈ 6 % per
/// component here), symmetric within 5 %, positive-definite; a misplaced √2 of the
/// Mandel shear would put the shear block 40 % off the isotropic fit.
#[test]
fn table_writes_csv_netcdf_params_and_report() {
    let (dir, mut cmd) = table_command("table", SMALL_SWEEP);
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out_dir = dir.join("out");
    let csv = std::fs::read_to_string(out_dir.join("table.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 4, "a row per state");
    let col = |name: &str| {
        let k = header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("table.csv has `{name}`"));
        rows.iter().map(|r| r[k]).collect::<Vec<f64>>()
    };
    for name in [
        "p",
        "phi",
        "coordination_corrected",
        "anisotropy",
        "bulk_modulus",
        "shear_modulus",
        "coupling",
        "D_11",
        "D_66",
        "D_loading_34",
        "triaxial_peak_stress_ratio",
        "oedometric_residual_phi",
    ] {
        assert!(col(name).iter().all(|v| v.is_finite()), "{name} finite");
    }
    let p = col("p");
    assert!(
        p.windows(2).all(|w| w[1] > w[0]),
        "states in order of p: {p:?}"
    );
    for (k, ((a, s), e)) in col("tangent_anisotropy")
        .iter()
        .zip(col("asymmetry"))
        .zip(col("min_eigenvalue"))
        .enumerate()
    {
        assert!(
            *a < 0.15 && s < 0.05 && e > 0.0,
            "state {k}: anisotropy {a}, asymmetry {s}, min eigenvalue {e}"
        );
    }
    let series_header = {
        let text = std::fs::read_to_string(out_dir.join("paths/triaxial_p200.csv")).unwrap();
        text.lines().next().unwrap().to_string()
    };
    assert!(series_header.starts_with("stage,step,time,strain_xx"));
    assert_eq!(std::fs::read_dir(out_dir.join("paths")).unwrap().count(), 8);

    let nc = netcdf::open(out_dir.join("table.nc")).unwrap();
    assert_eq!(nc.dimension("state").unwrap().len(), 4);
    assert_eq!(nc.dimension("strain").unwrap().len(), 101);
    let v = nc.variable("triaxial_q").unwrap();
    let dims: Vec<String> = v.dimensions().iter().map(|d| d.name()).collect();
    assert_eq!(dims, ["state", "strain"]);
    for var in nc.variables() {
        assert!(var.attribute("units").is_some(), "{} has units", var.name());
    }
    assert!(nc.attribute("grainlaw_version").is_some() && nc.attribute("sweep").is_some());

    let params: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("params.json")).unwrap())
            .unwrap();
    for fit in [
        "pressure_fit",
        "coordination_fit",
        "bulk_modulus_fit",
        "shear_modulus_fit",
    ] {
        let f = &params[fit];
        assert!(
            f["params"].is_array() && f["uncertainty"].is_array(),
            "{fit}: {f}"
        );
        assert!(
            f["x_range"].is_array() && f["rms_residual"].is_number(),
            "{fit}"
        );
    }
    assert!(params["critical_stress_ratio"].is_array());
    assert_eq!(params["paths"].as_array().unwrap().len(), 8);
    let png = std::fs::read(out_dir.join("report.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

/// Bad sweep files are refused, naming the field, and nothing is written.
#[test]
fn bad_sweeps_are_refused_with_nothing_written() {
    for (text, expected) in [
        ("[sweep]\npressures = [100]\nprobes = true\n", "probes"),
        (
            "[sweep]\npressures = []\n[sweep.probe]\n",
            "sweep.pressures",
        ),
        ("[sweep]\npressures = [100]\n", "sweep"),
        (
            "[sweep]\npressures = [-5]\n[sweep.probe]\n",
            "preparation.pressure",
        ),
        (
            "[sweep]\npressures = [100]\n[sweep.probe]\nstrain = 0.5\n",
            "sweep.probe.strain",
        ),
        (
            "[[stage]]\npath = \"isotropic\"\n[sweep]\npressures = [100]\n[sweep.probe]\n",
            "[[sweep.path]]",
        ),
    ] {
        let (dir, mut cmd) = table_command("bad_sweep", text);
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{text}: refused");
        assert!(
            err.contains(expected),
            "{text}: error names `{expected}`: {err}"
        );
        assert!(!dir.join("out").exists(), "{text}: nothing written");
    }
}
