//! Issue 15, "hard cases in CI": scenes at the edges of what a DEM element test meets,
//! each run through the real `grainlaw run` on a small sample (≤ 300 spheres), a
//! preparation and a short test stage. Each must finish with no NaN in its series and
//! hold a physics figure within a stated tolerance, or say by name what it missed.
//! (Shear strain 10 is `tests/element_tests.rs`, an adhesive sample pulled to failure
//! `tests/cohesive.rs`.)
//!
//! Findings kept here as they were measured (VALIDATION.md, issue 15): the preparation
//! does not reach static equilibrium within its default cap for size ratio 10 (p holds
//! 1–5 % below the target at a fixed volume while the small spheres keep rearranging:
//! the relaxation at fixed volume never meets both criteria) nor from the gas at
//! p d/k = 1e-7 (the servo's integral winds up while the gas is far below the target,
//! and the compression at the default rate has an inertial number ~1 at that pressure).
//! Both end with exit code 5 and the end reason `not jammed (p below target …) at the
//! step cap`; the cases below run them the way that works and assert that.

use grainlaw_rve::packing::Packing;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `scene` with `grainlaw run … --quiet --threads 1` in a fresh folder: the exit
/// code, stderr, and the output folder.
fn run(name: &str, scene: &str) -> (Option<i32>, String, PathBuf) {
    let dir = std::env::temp_dir().join(format!("grainlaw_hard_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    let out = dir.join("out");
    let t0 = std::time::Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_grainlaw"))
        .arg("run")
        .arg(dir.join("scene.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--quiet", "--threads", "1"])
        .output()
        .unwrap();
    eprintln!("{name}: {:.1} s", t0.elapsed().as_secs_f64());
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    (o.status.code(), err, out)
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// series.csv as (header, rows), every cell a number; NaN only where README says a
/// column is NaN for a law without that quantity.
fn series(out: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let may_be_nan = ["mean_plastic_overlap", "temperature"];
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    for (k, row) in rows.iter().enumerate() {
        for (name, v) in header.iter().zip(row) {
            assert!(
                v.is_finite() || may_be_nan.contains(&name.as_str()),
                "series.csv row {k}: {name} = {v}"
            );
        }
    }
    assert!(rows.len() >= 2, "the preparation and the stage have rows");
    (header, rows)
}

fn column(header: &[String], row: &[f64], name: &str) -> f64 {
    let k = header.iter().position(|h| h == name).unwrap();
    row[k]
}

/// Every stress-controlled component held within the 1 % tracking tolerance, or a
/// warning naming it.
fn held_or_named(s: &serde_json::Value) {
    let warnings: Vec<&str> = s["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    for stage in s["stages"].as_array().unwrap() {
        let Some(errors) = stage["stress_tracking_error"].as_object() else {
            continue;
        };
        for (c, e) in errors {
            let e = e.as_f64().unwrap();
            assert!(
                e <= 0.01
                    || warnings
                        .iter()
                        .any(|w| w.contains(&format!("stress_{c} missed"))),
                "{}: stress_{c} missed by {e} without a warning: {warnings:?}",
                stage["name"]
            );
        }
    }
}

/// The touching pairs of a packing (overlap > 0, nearest periodic image): (i, j, δ).
fn touching(p: &Packing) -> Vec<(usize, usize, f64)> {
    let (h, inv) = (p.cell.matrix(), p.cell.inverse());
    let x = &p.particles.x;
    let r = &p.particles.radius;
    let mut pairs = Vec::new();
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let mut s: Vector3<f64> = inv * (x[i] - x[j]);
            s.apply(|c| *c -= c.round());
            let overlap = r[i] + r[j] - (h * s).norm();
            if overlap > 0.0 {
                pairs.push((i, j, overlap));
            }
        }
    }
    pairs
}

/// Size ratio 10 (radii uniform in [r, 10 r]): a linked-cell grid sized by the largest
/// sphere holds up to ~10³ small ones per cell, and a small sphere meets a big one
/// across cells of the big one's reach. The neighbour list must find those pairs: the
/// engine's contact count (coordination 2 N_c/N of the prepared row) equals the touching
/// pairs found by an all-pairs search of `prepared.data` (to within 1 %: the file's
/// 17-digit positions against the engine's own list), and among them are small–big
/// pairs (both radii at the ends of the range). The preparation at the default cap does
/// not reach static equilibrium (a finding, see the top): it is run to 4000 t_c with
/// `allow_unconverged`, and must then say so by name, with p within the 5 % band in
/// which the preparation holds it.
#[test]
fn size_ratio_ten_finds_small_big_contacts() {
    let scene = r#"seed = 1
[particles]
count = 300
size_ratio = 10.0
[contact.normal]
model = "linear"
stiffness = 1e5
restitution = 0.5
[preparation]
pressure = 100.0
kinetic_ratio = 1e-3
max_time = 4000.0
allow_unconverged = true
[output]
plot = false
parquet = false
netcdf = false
[[stage]]
path = "triaxial"
rate = 1e-5
strain = 2e-4
"#;
    let (code, err, out) = run("size_ratio_10", scene);
    assert_eq!(code, Some(0), "{err}");
    let s = summary(&out);
    let prep = s["stages"][0]["end"].as_str().unwrap();
    let (header, rows) = series(&out);
    let p0 = column(&header, &rows[0], "p");
    if prep != "equilibrium" {
        assert!(prep.contains("step cap"), "{prep}");
        assert!(
            err.contains("without static equilibrium"),
            "the unconverged preparation is named: {err}"
        );
    }
    assert!(
        (p0 - 100.0).abs() <= 0.05 * 100.0 || prep == "equilibrium",
        "p = {p0}: {prep}"
    );
    held_or_named(&s);

    let packing = Packing::read_lammps_data(&out.join("prepared.data")).unwrap();
    let r = &packing.particles.radius;
    let n = r.len();
    let (r_min, r_max) = (
        packing.particles.min_radius(),
        r.iter().cloned().fold(0.0, f64::max),
    );
    assert!(r_max / r_min > 8.0, "size ratio {}", r_max / r_min);
    let pairs = touching(&packing);
    let engine = column(&header, &rows[0], "coordination") * n as f64 / 2.0;
    let found = pairs.len() as f64;
    assert!(
        (engine - found).abs() <= 0.01 * found,
        "contacts: engine {engine}, all-pairs search {found}"
    );
    // Small: in the lower fifth of the radius range; big: in the upper fifth.
    let small = r_min + 0.2 * (r_max - r_min);
    let big = r_max - 0.2 * (r_max - r_min);
    let small_big = pairs
        .iter()
        .filter(|&&(i, j, _)| r[i].min(r[j]) < small && r[i].max(r[j]) > big)
        .count();
    eprintln!(
        "size ratio 10: {prep}; p = {p0:.4e}; {found} contacts (engine {engine}), \
         {small_big} small–big"
    );
    assert!(small_big > 0, "no small–big contact among {found}");
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

/// Hertz with E = 70 GPa (glass or aluminium, SI units, d = 1 mm, ρ = 2500 kg/m³) at
/// p = 100 kPa. The time step follows the stiff contact: `contact_time` is Hertz's
/// t_c = 2.94328 δ_max/v, δ_max = (15 m* v²/(16 E* √R*))^{2/5} (Johnson 1985, §11.4)
/// of the smallest pair at the 1 m/s reference speed (to 1e-9: a closed form), dt is
/// t_c/50, and the stiffest contact of the prepared packing (its largest overlap,
/// stiffness dF/dδ = 2 E* √(R* δ)) lasts π √(m*/k), asked ≥ 40 dt: within 20 % of the
/// 50 steps per contact aimed at, so the step resolves the contacts that are there
/// (measured 49 dt: at this p the static contacts are as stiff as a 1 m/s impact; the
/// step does not follow p, so a much higher p would come below 50). The preparation reaches its
/// target (p within its 1 % tolerance), and the energy balance of the test stage
/// closes to 1e-3 of the work (measured 1e-7: second order in dt).
#[test]
fn hertz_seventy_gigapascal_steps_with_the_stiff_contact() {
    let scene = r#"seed = 1
[particles]
count = 150
radius = 5e-4
density = 2500.0
[contact.normal]
model = "hertz"
youngs = 7e10
poisson = 0.25
restitution = 0.5
[contact.tangential]
model = "none"
[preparation]
pressure = 1e5
kinetic_ratio = 1e-3
[output]
plot = false
parquet = false
netcdf = false
[[stage]]
path = "triaxial"
rate = 1e-5
strain = 1e-3
"#;
    let (code, err, out) = run("hertz_70GPa", scene);
    assert_eq!(code, Some(0), "{err}");
    let s = summary(&out);
    assert_eq!(s["stages"][0]["end"], "equilibrium", "{}", s["stages"][0]);
    let (header, rows) = series(&out);
    let p0 = column(&header, &rows[0], "p");
    assert!((p0 - 1e5).abs() <= 0.01 * 1e5, "p = {p0}");
    held_or_named(&s);

    let e_star = 7e10 / (2.0 * (1.0 - 0.25f64 * 0.25));
    let packing = Packing::read_lammps_data(&out.join("prepared.data")).unwrap();
    let pp = &packing.particles;
    let mass = |i: usize| 1.0 / pp.inv_mass[i];
    let m_min = (0..pp.len()).map(mass).fold(f64::INFINITY, f64::min);
    let (m_red, r_eff) = (0.5 * m_min, 0.5 * pp.min_radius());
    let dmax = (15.0 * m_red / (16.0 * e_star * r_eff.sqrt())).powf(0.4);
    let t_c = 2.943_28 * dmax;
    let (dt, contact_time) = (
        s["dt"].as_f64().unwrap(),
        s["contact_time"].as_f64().unwrap(),
    );
    assert!(
        (contact_time - t_c).abs() < 1e-9 * t_c,
        "t_c {contact_time} vs {t_c}"
    );
    assert!(
        (dt - t_c / 50.0).abs() < 1e-9 * dt,
        "dt {dt} vs t_c/50 {}",
        t_c / 50.0
    );
    let pairs = touching(&packing);
    assert!(!pairs.is_empty());
    let period = pairs
        .iter()
        .map(|&(i, j, d)| {
            let r = pp.radius[i] * pp.radius[j] / (pp.radius[i] + pp.radius[j]);
            let m = mass(i) * mass(j) / (mass(i) + mass(j));
            let k = 2.0 * e_star * (r * d).sqrt();
            std::f64::consts::PI * (m / k).sqrt()
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "Hertz 70 GPa: dt = {dt:e}, t_c(1 m/s) = {t_c:e}, stiffest contact π√(m*/k) = {period:e}"
    );
    assert!(period >= 40.0 * dt, "{period} < 40 dt = {}", 40.0 * dt);
    let last = rows.last().unwrap();
    let w = column(&header, last, "input_work");
    let open = column(&header, last, "energy_balance_error");
    assert!(w > 0.0 && open.abs() < 1e-3 * w, "W = {w}, open {open}");
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

/// Near-zero pressure, p d/k = 1e-7 (linear springs k = 1e5, d = 1, p = 1e-2): the
/// packing is a hair from its jamming point. Reached by unloading a packing prepared
/// (frictionless) at p d/k = 1e-4 under stress control, with the default friction 0.5
/// in the stage (the direct compression from the gas does not get there, see the top).
/// The unloading by three decades outruns the packing: it loses its contacts (Z ≈ 0.3,
/// I ≈ 0.2) and jams again after ~15 time units; the servo's misses on the way are
/// warned about by name. Over the last quarter of the stage the mean p is within the
/// servo's 1 % tolerance of the target, and the overlaps follow Luding's scaling: with
/// p = Z φ k δ/(π d²) (the virial of N_c = Z N/2 linear contacts of length d),
/// δ/d = π (p d/k)/(Z φ) ≈ p d/k for Z φ ≈ π. The rms overlap δ_rms = √(2 E_el/(k N_c))
/// (E_el = Σ ½ k δ², plus the small energy of the tangential springs) is asked within a
/// factor 3 of p d/k: Z is 3.5 here with the rattlers counted, and the rms of a broad
/// force distribution exceeds its mean (measured 1.9 p d/k, the virial value 1.4).
#[test]
fn near_zero_pressure_overlaps_scale_with_p_d_over_k() {
    let scene = r#"seed = 1
[particles]
count = 200
[contact.normal]
model = "linear"
stiffness = 1e5
restitution = 0.5
[preparation]
pressure = 10.0
[output]
plot = false
parquet = false
netcdf = false
[[stage]]
name = "unload to p d/k = 1e-7"
path = "custom"
time = 30.0
control.xx = { stress = -1e-2 }
control.yy = { stress = -1e-2 }
control.zz = { stress = -1e-2 }
"#;
    let (code, err, out) = run("p_d_over_k_1e-7", scene);
    assert_eq!(code, Some(0), "{err}");
    let s = summary(&out);
    assert_eq!(s["stages"][0]["end"], "equilibrium", "{}", s["stages"][0]);
    let (header, rows) = series(&out);
    let p0 = column(&header, &rows[0], "p");
    assert!((p0 - 10.0).abs() <= 0.01 * 10.0, "prepared p = {p0}");
    held_or_named(&s);
    let errors = s["stages"][1]["stress_tracking_error"].as_object().unwrap();
    assert_eq!(errors.len(), 3, "{errors:?}");
    let (k, d, target) = (1e5, 1.0, 1e-2);
    let stage: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| column(&header, r, "stage") == 1.0)
        .collect();
    let tail = &stage[3 * stage.len() / 4..];
    let p = tail.iter().map(|r| column(&header, r, "p")).sum::<f64>() / tail.len() as f64;
    assert!(
        (p - target).abs() <= 0.01 * target,
        "mean p of the last quarter = {p}"
    );
    let last = rows.last().unwrap();
    let z = column(&header, last, "coordination");
    let phi = column(&header, last, "phi");
    let n_c = z * 200.0 / 2.0;
    let delta_rms = (2.0 * column(&header, last, "elastic_energy") / (k * n_c)).sqrt();
    let pdk = column(&header, last, "p") * d / k;
    let virial = std::f64::consts::PI * pdk / (z * phi);
    eprintln!(
        "p d/k = {pdk:.3e}: δ_rms/d = {:.3e}, π (p d/k)/(Z φ) = {virial:.3e} (Z = {z}, φ = {phi:.4})",
        delta_rms / d
    );
    let ratio = delta_rms / d / pdk;
    assert!(
        (1.0 / 3.0..3.0).contains(&ratio),
        "δ/d over p d/k = {ratio}"
    );
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}
