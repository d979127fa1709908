//! Element tests end to end: every scene of data/scenes runs; the servo holds its
//! targets; frictionless packings near jamming; large simple shear with energy
//! bookkeeping; bad scenes refused.
//!
//! To fit CI (2 cores, minutes) the runs use N = 250 spheres prepared once per pressure
//! and shared through `preparation.load`, and the scenes' strains are shortened; what is
//! asserted is stated with its source at each test.

use grainlaw::cli::run::{run_scene, Outcome};
use grainlaw::driver::experiment::Row;
use grainlaw::scene::{Direction, Path as LoadPath, Scene, Stage};
use grainlaw_rve::contact::TangentialSpec;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainlaw_et_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// 250 frictionless spheres (w = 1.5) prepared to `pressure` (reduced units, k = 1e5,
/// d = 1: p d/k = pressure·1e-5), saved once per test binary.
fn prepared(pressure: f64) -> PathBuf {
    static LOW: OnceLock<PathBuf> = OnceLock::new();
    static HIGH: OnceLock<PathBuf> = OnceLock::new();
    let cell = if pressure < 50.0 { &LOW } else { &HIGH };
    cell.get_or_init(|| prepare(pressure, 250)).clone()
}

fn prepare(pressure: f64, count: usize) -> PathBuf {
    {
        let mut s = Scene::default();
        s.particles.count = count;
        s.preparation.pressure = Some(pressure);
        s.contact.tangential = TangentialSpec::None(Default::default());
        s.stages = vec![Stage {
            path: LoadPath::Isotropic,
            strain: Some(1e-4),
            ..Stage::default()
        }];
        s.output.plot = false;
        let out = temp(&format!("prepared_{pressure}_{count}"));
        run_scene(&s, &out, true, Some(1)).expect("preparation runs");
        out.join("prepared.data")
    }
}

fn load_scene(path: &Path) -> Scene {
    Scene::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn column(rows: &[Row], stage: usize, f: impl Fn(&Row) -> f64) -> Vec<f64> {
    rows.iter().filter(|r| r.stage == stage).map(f).collect()
}

fn run(scene: &Scene, name: &str) -> (Outcome, PathBuf) {
    let out = temp(name);
    let o = run_scene(scene, &out, true, Some(1)).unwrap_or_else(|e| panic!("{name}: {e}"));
    (o, out)
}

/// Every scene in data/scenes runs (from a shared prepared state, strains ×1/4, rates
/// ×4) and writes its series as CSV, Parquet and NetCDF, a summary and a plot, with no
/// NaN anywhere.
#[test]
fn every_scene_in_data_scenes_runs() {
    let mut names: Vec<PathBuf> = std::fs::read_dir(repo("data/scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        // Sweep files (a `[sweep]` table, no stages) are `grainlaw table`'s, compare
        // files (`[compare]`) `grainlaw compare`'s (tests/compare.rs) and accuracy files
        // (`[accuracy]`) `grainlaw accuracy`'s (tests/accuracy.rs), not scenes.
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .filter(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            !text.contains("\n[sweep]")
                && !text.contains("\n[compare]")
                && !text.contains("\n[accuracy]")
        })
        .collect();
    names.sort();
    assert!(names.len() >= 8, "a scene per path: {names:?}");
    for path in names {
        let mut scene = load_scene(&path);
        let p = scene.preparation.pressure.unwrap_or(100.0);
        scene.preparation.load = Some(prepared(p));
        for st in &mut scene.stages {
            st.strain = st.strain.map(|e| e / 4.0);
            st.time = st.time.map(|t| t / 4.0);
            st.rate *= 4.0;
        }
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let (o, out) = run(&scene, &name);
        assert_eq!(
            o.stages.len(),
            scene.stages.len() + 1,
            "{name}: every stage ran"
        );
        assert!(
            o.rows.len() > 10 * scene.stages.len(),
            "{name}: {} rows",
            o.rows.len()
        );
        for r in &o.rows {
            let t = &r.tensors;
            let values = [
                t.p,
                t.q,
                t.volume_fraction,
                r.kinetic_energy,
                r.elastic_energy,
                r.inertial_number,
            ];
            assert!(
                values.iter().all(|v| v.is_finite()),
                "{name}: non-finite row {values:?}"
            );
        }
        for file in [
            "series.csv",
            "series.parquet",
            "series.nc",
            "summary.json",
            "plot.png",
            "prepared.data",
        ] {
            assert!(out.join(file).exists(), "{name}: {file} missing");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// Servo, triaxial compression at constant lateral stress (issue 4: the controlled
/// components within 1 % of their targets after the transient, taken as the first 10 %
/// of the stage). The target is the lateral stress at the stage start. The servo reads
/// the reported stress: the contact virial the force pass summed, at the positions the
/// forces were evaluated at, where the series coarse-grains the snapshot after the
/// step's O(dt²) position corrections of the pairs that touched or parted (with this
/// law's jumping dashpot). Each correction is J/m (θ dt)²/2 with the jump J = γ v_n at
/// the impact speed: `rve/tests/energy.rs` bounds the difference by 1e-5 of the stress
/// in a packing agitated at v ≈ 3; here, at the quasi-static speeds of the servo's
/// stage, it is 1.1e-12 (measured), and 1e-10 is asserted.
#[test]
fn servo_holds_the_lateral_stress_of_a_triaxial_test() {
    let mut scene = load_scene(&repo("data/scenes/triaxial.toml"));
    scene.preparation.load = Some(prepared(100.0));
    scene.stages.truncate(1);
    scene.stages[0].strain = Some(0.05);
    let (o, out) = run(&scene, "servo_triaxial");
    let start = &o.rows[0];
    let target = 0.5 * (start.tensors.stress[(0, 0)] + start.tensors.stress[(1, 1)]);
    assert!(
        (start.tensors.p - 100.0).abs() < 1.0,
        "prepared p = {}",
        start.tensors.p
    );
    let stage: Vec<&Row> = o.rows.iter().filter(|r| r.stage == 1).collect();
    let mut worst = 0.0f64;
    for r in &stage[stage.len() / 10..] {
        for a in 0..2 {
            let s = r.tensors.stress[(a, a)];
            assert!(
                ((s - target) / target).abs() < 0.01,
                "σ_{a}{a} = {s} vs target {target} at strain {}",
                r.strain[(2, 2)]
            );
        }
        let off = (r.servo_stress - r.tensors.stress).norm() / r.tensors.stress.norm();
        assert!(
            off < 1e-10,
            "the servo's stress is off the reported one by {off:e}"
        );
        worst = worst.max(off);
    }
    eprintln!("the servo's stress is off the reported one by at most {worst:.1e}");
    let q_over_p = stage.last().unwrap().tensors.stress_ratio;
    assert!(
        q_over_p > 0.5,
        "friction 0.5 carries a deviator: q/p = {q_over_p}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Servo, a stress-controlled isotropic step from p = 100 to 150: reaches the target
/// within 1 % and does not overshoot it by more than 1 %.
#[test]
fn servo_reaches_a_stress_step_without_overshoot() {
    let mut scene = load_scene(&repo("data/scenes/custom.toml"));
    scene.preparation.load = Some(prepared(100.0));
    scene.stages.remove(0);
    let (o, out) = run(&scene, "servo_step");
    let p = column(&o.rows, 1, |r| r.tensors.p);
    let last = *p.last().unwrap();
    assert!((last - 150.0).abs() < 1.5, "final p = {last}");
    let peak = p.iter().cloned().fold(0.0, f64::max);
    assert!(peak < 151.5, "overshoot: peak p = {peak}");
    let _ = std::fs::remove_dir_all(&out);
}

/// Frictionless packing just above jamming (p d/k = 1e-4): the corrected coordination
/// is between 5.8 and 6.3 (isostatic 6, Göncü, Durán & Luding 2010), and compression
/// stiffens it. Over the first step of volumetric strain (0.002) oedometric compression
/// of the same state follows the isotropic C*(φ) within 5 % and p(φ) within 10 %
/// (Kumar et al. 2014 find both paths on one p(φ) and C(φ) for frictionless packings).
/// Only the first step is compared: in Kumar, Luding & Magnanimo (2014, Acta Mech.
/// 225, 2319) volumetric and deviatoric parts couple through an anisotropy modulus
/// proportional to the deviatoric fabric, which is nil at the isotropic start and grows
/// along the oedometric path only. Near jamming p depends on the strain rate by several
/// per cent even at I ≈ 4e-4 (measured: 8 % between two rates a factor 3 apart), so
/// both paths are compared in static equilibrium: steps of volumetric strain 0.002
/// followed by a relaxation at fixed cell, N = 1000; the oedometric state is
/// interpolated in φ between the isotropic ones.
///
/// The tolerances are measured, over five packings (seeds 1, 12, 13, 14, 15 with the
/// virial summed in the force pass; VALIDATION.md, "Near jamming, frictionless"):
/// after the first step C* differs by 0.1–2.0 % and p by 0.3–7.7 %. p ∝ φ − φ_J here,
/// and the deviatoric strain's rearrangements move φ_J by some 1e-4 of the ~1e-3
/// distance, which is the p spread; 5 % in p held on one packing only. After three or
/// four steps the paths differ by up to 25 % in p, either way, and are printed, not
/// asserted. A relaxation at fixed cell may also lower p (a rearrangement: 120 → 106 on
/// seed 13), so p is asserted to grow from the prepared state and over the four steps,
/// not step by step.
#[test]
fn frictionless_packing_near_jamming_isotropic_and_oedometric_agree() {
    let state = prepare(10.0, 1000);
    let steps = |path: LoadPath| {
        let mut s = load_scene(&repo("data/scenes/isotropic.toml"));
        s.preparation.load = Some(state.clone());
        let hold = Stage {
            name: "relax".into(),
            path: LoadPath::Custom,
            control: grainlaw::scene::Control {
                xx: Some(grainlaw::scene::Component::Rate(0.0)),
                ..Default::default()
            },
            strain: None,
            time: Some(1.0),
            ..Stage::default()
        };
        let compress = Stage {
            path,
            direction: Direction::Loading,
            rate: 2e-5,
            strain: Some(if path == LoadPath::Isotropic {
                0.002 / 3.0
            } else {
                0.002
            }),
            ..Stage::default()
        };
        s.stages = (0..4)
            .flat_map(|_| [compress.clone(), hold.clone()])
            .collect();
        s.output.rows_per_stage = 10;
        s
    };
    let (a, out_a) = run(&steps(LoadPath::Isotropic), "jam_iso");
    let (b, out_b) = run(&steps(LoadPath::Oedometric), "jam_oedo");
    let prepared = &a.rows[0].tensors;
    assert!(
        (5.8..=6.3).contains(&prepared.coordination_corrected),
        "C* = {} at p = {}",
        prepared.coordination_corrected,
        prepared.p
    );
    // The prepared state, then the last row of each relaxation stage (2, 4, 6, 8):
    // (φ, p, C*).
    let relaxed = |o: &Outcome| -> Vec<(f64, f64, f64)> {
        let mut v = vec![(
            prepared.volume_fraction,
            prepared.p,
            prepared.coordination_corrected,
        )];
        for st in [2, 4, 6, 8] {
            let r = o.rows.iter().rfind(|r| r.stage == st).unwrap();
            v.push((
                r.tensors.volume_fraction,
                r.tensors.p,
                r.tensors.coordination_corrected,
            ));
        }
        v
    };
    let (ca, cb) = (relaxed(&a), relaxed(&b));
    for c in [&ca, &cb] {
        assert!(
            c[1..].iter().all(|s| s.1 > c[0].1) && c[c.len() - 1].1 > c[1].1,
            "compression stiffens the packing: (φ, p, C*) = {c:?}"
        );
    }
    let interp = |phi: f64| -> Option<(f64, f64)> {
        ca.windows(2)
            .find(|w| w[0].0 <= phi && phi <= w[1].0)
            .map(|w| {
                let t = (phi - w[0].0) / (w[1].0 - w[0].0);
                (
                    w[0].1 + t * (w[1].1 - w[0].1),
                    w[0].2 + t * (w[1].2 - w[0].2),
                )
            })
    };
    // (step, φ, p iso, p oedometric, C* iso, C* oedometric) where the isotropic states
    // bracket the oedometric one.
    let compared: Vec<_> = (1..cb.len())
        .filter_map(|k| {
            let (phi, pb, zb) = cb[k];
            interp(phi).map(|(pa, za)| (k, phi, pa, pb, za, zb))
        })
        .collect();
    for &(k, phi, pa, pb, za, zb) in &compared {
        eprintln!(
            "step {k}: φ {phi:.5}: p {pa:.2} (iso) {pb:.2} (oedometric), {:+.1} %; \
             C* {za:.3} {zb:.3}",
            100.0 * (pb - pa) / pa
        );
    }
    match compared.first() {
        Some(&(1, phi, pa, pb, za, zb)) => assert!(
            (pa - pb).abs() < 0.10 * pa && (za - zb).abs() < 0.05 * za,
            "first step, φ = {phi}: p iso {pa} vs oedometric {pb}, C* {za} vs {zb}"
        ),
        _ => panic!("the first oedometric state {:?} is outside {ca:?}", cb[1]),
    }
    let _ = std::fs::remove_dir_all(&out_a);
    let _ = std::fs::remove_dir_all(&out_b);
}

/// Simple shear of a frictional packing to shear strain 10 (at I ≈ 1e-2, faster than
/// quasi-static so that it fits CI): no particle lost, no NaN, a steady stress ratio
/// (mean τ/p over the third and the last quarter of the run within 10 %), and the energy
/// balance W = ΔK + ΔE_el + D closes within 1 % of W. D is the work of the contact
/// forces not stored elastically, so the balance checks the integrator's kinetic
/// energy against the work computed from the reported stress (SLLOD term included).
#[test]
fn simple_shear_to_strain_ten_is_steady_and_closes_the_energy_balance() {
    let mut scene = load_scene(&repo("data/scenes/simple_shear.toml"));
    scene.preparation.load = Some(prepared(100.0));
    scene.stages[0].lateral_stress = None;
    scene.stages[0].strain = Some(10.0);
    scene.stages[0].rate = 1e-3;
    scene.output.rows_per_stage = 200;
    let (o, out) = run(&scene, "shear10");
    assert_eq!(o.particles, 250);
    let rows: Vec<&Row> = o.rows.iter().filter(|r| r.stage == 1).collect();
    // L_xy > 0 (x velocity grows with y): the Cauchy shear stress σ_xy is positive.
    let tau: Vec<f64> = rows
        .iter()
        .map(|r| r.tensors.stress[(0, 1)] / r.tensors.p)
        .collect();
    assert!(tau.iter().all(|t| t.is_finite()));
    let n = tau.len();
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (third, last) = (mean(&tau[n / 2..3 * n / 4]), mean(&tau[3 * n / 4..]));
    assert!(
        last > 0.1,
        "a frictional packing resists shear: τ/p = {last}"
    );
    assert!(
        (third - last).abs() < 0.1 * last,
        "steady: {third} then {last}"
    );
    let start = &o.rows[0];
    let end = rows.last().unwrap();
    let w = end.input_work;
    let stored =
        (end.kinetic_energy - start.kinetic_energy) + (end.elastic_energy - start.elastic_energy);
    let balance = stored + end.dissipated_energy;
    assert!(w > 0.0);
    assert!(
        (balance - w).abs() < 0.01 * w,
        "W = {w}, ΔK + ΔE + D = {balance}"
    );
    // The same balance with D from the laws' own channels (dashpots and sliding here):
    // first order in dt for a normal dashpot with friction (VALIDATION.md), 1 % of W
    // at the default t_c/50.
    let d = end.dissipation;
    assert!(d.viscous > 0.0 && d.sliding > 0.0, "{d:?}");
    assert!(
        end.energy_balance_error.abs() < 0.01 * w,
        "W = {w}, W − ΔK − ΔE − Σ D = {}",
        end.energy_balance_error
    );
    assert!(
        o.warnings.iter().any(|m| m.contains("inertial number")),
        "the fast run is flagged"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Bad scenes are refused with the field, the value and the valid range, and leave no
/// output folder behind.
#[test]
fn bad_scenes_are_refused_and_write_nothing() {
    let cases = [
        ("bogus = 1\n", "bogus"),
        ("[particles]\nradius = -0.5\n", "particles.radius"),
        ("[particles]\nsize_ratio = 0.5\n", "particles.size_ratio"),
        // With a stage: a scene without one is refused before the time step is chosen.
        (
            "[time_step]\ndt = 0.01\n[[stage]]\nstrain = 0.01\n",
            "time step dt",
        ),
        (
            "[preparation]\npressure = 100.0\nvolume_fraction = 0.9\n",
            "exactly one",
        ),
        ("[preparation]\npressure = -5.0\n", "preparation.pressure"),
        (
            "[[stage]]\npath = \"triaxial\"\nrate = 0.5\n",
            "stage[0].rate",
        ),
    ];
    for (k, (text, needle)) in cases.iter().enumerate() {
        let dir = temp(&format!("bad_{k}"));
        std::fs::create_dir_all(&dir).unwrap();
        let scene = dir.join("scene.toml");
        std::fs::write(&scene, text).unwrap();
        let out = dir.join("out");
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_grainlaw"))
            .args([
                "run",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{text}: accepted");
        assert!(
            err.contains(needle),
            "{text}: `{err}` does not name `{needle}`"
        );
        assert!(!out.exists(), "{text}: wrote {}", out.display());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
