//! The lecture's cohesive element tests (issue 12): uniaxial compression–tension of an
//! adhesive sample (`data/scenes/uniaxial_tension.toml`) and the sintering sequence
//! (`data/scenes/sintering.toml`), run as shipped but with N = 250 spheres started from
//! a packing prepared once (`preparation.load`) to fit CI (2 cores, 150 s in all). Each
//! test states the physics it checks and where its tolerance comes from.

use grainlaw::cli::run::{run_scene, Outcome};
use grainlaw::driver::experiment::{Row, StageReport};
use grainlaw::outputs::series;
use grainlaw::scene::{Path as LoadPath, Scene, Stage};
use grainlaw_rve::contact::{NormalSpec, TangentialSpec};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const COUNT: usize = 250;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainlaw_coh_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn load_scene(name: &str) -> Scene {
    let path = repo(&format!("data/scenes/{name}.toml"));
    Scene::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// COUNT frictionless linear spheres jammed at `pressure`, saved once per pressure: the
/// scenes' own preparation then only re-equilibrates them with their law.
fn prepared(pressure: f64) -> PathBuf {
    static LOW: OnceLock<PathBuf> = OnceLock::new();
    static HIGH: OnceLock<PathBuf> = OnceLock::new();
    let cell = if pressure < 50.0 { &LOW } else { &HIGH };
    cell.get_or_init(|| {
        let mut s = Scene::default();
        s.particles.count = COUNT;
        s.preparation.pressure = Some(pressure);
        s.contact.tangential = TangentialSpec::None(Default::default());
        s.stages = vec![Stage {
            path: LoadPath::Isotropic,
            strain: Some(1e-4),
            ..Stage::default()
        }];
        s.output.plot = false;
        let out = temp(&format!("prepared_{pressure}"));
        run_scene(&s, &out, true, Some(1)).expect("preparation runs");
        out.join("prepared.data")
    })
    .clone()
}

fn run(mut scene: Scene, name: &str) -> Outcome {
    scene.particles.count = COUNT;
    scene.preparation.load = Some(prepared(scene.preparation.pressure.unwrap()));
    scene.output.parquet = false;
    scene.output.netcdf = false;
    scene.output.plot = false;
    let out = temp(name);
    let o = run_scene(&scene, &out, true, Some(1)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let _ = std::fs::remove_dir_all(&out);
    o
}

/// The uniaxial tension scene with adhesion stiffness kc.
fn tension(kc: f64) -> Outcome {
    let mut scene = load_scene("uniaxial_tension");
    match &mut scene.contact.normal {
        NormalSpec::Hysteretic(h) => h.adhesion_stiffness = kc,
        other => panic!("uniaxial_tension.toml: hysteretic law expected, got {other:?}"),
    }
    run(scene, &format!("tension_{kc}"))
}

fn stage<'a>(o: &'a Outcome, name: &str) -> &'a StageReport {
    o.stages
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("no stage {name}: {:?}", o.stages))
}

fn strength(o: &Outcome, name: &str) -> f64 {
    stage(o, name)
        .tensile_strength
        .expect("a test stage reports its tensile strength")
}

/// Luding (2008): a contact loaded to δ_max and pulled back leaves the k2 line at the
/// adhesive branch at δ_min = (k2 − k1)/(k2 + kc) δ_max, where it carries its largest
/// pull-off force kc δ_min = kc (k2 − k1)/(k2 + kc) δ_max; at a fixed loading history that
/// grows with kc (d/dkc > 0: 1e4, 1.67e4, 2.5e4 × δ_max for kc/k1 = 0.5, 1, 2 with
/// k1/k2 = 1/2), and so must the stress at which the network of such contacts fails in
/// tension. Measured (N = 250): the strengths are far apart (VALIDATION.md, ~2× per
/// doubling of kc), so a strict increase by at least 10 % per step is asked, well above
/// the sample-to-sample scatter of a few percent.
///
/// Also the reliability case of issue 15, "an adhesive sample pulled to failure": the
/// run finishes, its series has no NaN, the tension stage ends on `failure` with the
/// strain there, and a stress target missed by more than 1 % is warned about by name.
#[test]
fn tensile_strength_grows_with_the_adhesion_stiffness() {
    let kcs = [2.5e4, 5e4, 1e5];
    let outcomes: Vec<Outcome> = std::thread::scope(|s| {
        let handles: Vec<_> = kcs.iter().map(|&kc| s.spawn(move || tension(kc))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let strengths: Vec<f64> = outcomes
        .iter()
        .map(|o| strength(o, "uniaxial tension"))
        .collect();
    eprintln!("tensile strength for kc/k1 = 0.5, 1, 2: {strengths:?}");
    for w in strengths.windows(2) {
        assert!(w[1] > 1.1 * w[0], "strength grows with kc: {strengths:?}");
    }
    assert!(strengths[0] > 0.0, "adhesive samples carry tension");
    for (o, kc) in outcomes.iter().zip(kcs) {
        pulled_to_failure(o, kc);
    }
}

/// The tension stage of an adhesive sample ends on failure, past its peak, with finite
/// rows and either held stresses or a warning naming the missed component.
fn pulled_to_failure(o: &Outcome, kc: f64) {
    let t = stage(o, "uniaxial tension");
    assert_eq!(t.end, "failure", "kc = {kc}: {t:?}");
    let peak = t.strain_at_peak.unwrap();
    let fail = t.strain_at_failure.expect("failure gives its strain");
    assert!(fail > peak && peak > 0.0, "kc = {kc}: {peak} then {fail}");
    let cols = series::columns();
    for r in &o.rows {
        for c in cols.iter().filter(|c| c.name != "temperature") {
            let v = (c.value)(r);
            assert!(
                v.is_finite(),
                "kc = {kc}: {} = {v} at step {}",
                c.name,
                r.step
            );
        }
    }
    for (name, e) in &t.stress_tracking_error {
        if *e > 0.01 {
            assert!(
                o.warnings
                    .iter()
                    .any(|w| w.contains(&format!("stress_{name} missed"))),
                "kc = {kc}: stress_{name} missed by {e} without a warning: {:?}",
                o.warnings
            );
        }
    }
}

/// Without adhesion (kc = 0) nothing pulls: the largest principal stress of the tension
/// stage is noise, the kinetic stress and the servo's residual about its zero targets.
/// Measured 0.02–0.06 (N = 500 and 250), against 27 for kc/k1 = 0.5; asked below 1 % of
/// the preparation pressure p = 100, so a law that leaked adhesion (strengths of 10 and
/// more) fails. The stage ends on `failure` at once or by its strain: both are right for
/// a sample with no strength.
#[test]
fn no_adhesion_no_tensile_strength() {
    let o = tension(0.0);
    let s = strength(&o, "uniaxial tension");
    eprintln!("kc = 0: tensile strength {s:e}");
    assert!(s.abs() < 1.0, "kc = 0 has no tensile strength: {s}");
    let end = &stage(&o, "uniaxial tension").end;
    assert!(end == "failure" || end == "strain", "{end}");
}

/// The sintering scene at the confining pressure `pressure`; `sintered = false` keeps
/// heating and sintering at room temperature (the scene's T = 0.3).
fn sintering(pressure: f64, sintered: bool) -> Outcome {
    let mut scene = load_scene("sintering");
    for st in scene.stages.iter_mut() {
        for c in [&mut st.control.xx, &mut st.control.yy, &mut st.control.zz] {
            if let Some(grainlaw::scene::Component::Stress(x)) = c {
                if *x < 0.0 {
                    *x = -pressure;
                }
            }
        }
        if !sintered && (st.name == "heating" || st.name == "sintering") {
            st.contact
                .get_mut("normal")
                .expect("the stage sets the temperature")
                .insert("temperature".into(), 0.3);
        }
    }
    run(scene, &format!("sinter_{pressure}_{sintered}"))
}

fn phi_rise(o: &Outcome) -> f64 {
    let stages: Vec<&str> = o.stages.iter().map(|s| s.name.as_str()).collect();
    let k = stages.iter().position(|n| *n == "sintering").unwrap();
    let phi = |r: Option<&Row>| r.unwrap().tensors.volume_fraction;
    let before = phi(o.rows.iter().rfind(|r| r.stage == k - 1));
    let after = phi(o.rows.iter().rfind(|r| r.stage == k));
    after - before
}

/// The sintering sequence (Luding, Manetsberger & Müllers 2005) through all its stages.
/// (1) Under a held pressure the plastic overlap grows as dδ0/dt = f/η(T), f the
/// contact force, which is proportional to p (f ≈ π p d²/(φ C)); the strain rate of
/// densification follows δ0, so the density rises during sintering, ~10× faster at
/// p = 100 than at p = 10 for networks of about the same geometry. Measured (N = 500)
/// Δφ = 0.0094 and 0.0011 (ratio 8.6–9.4); asked: a rise at both pressures above
/// the servo's noise in φ (1e-5) and a ratio above 3, which a rate not proportional to
/// the force (or no sintering) misses. (2) The sintered sample is stronger in tension
/// than the same sequence at room temperature (η(0.3)/η(1) = e^11.7: no growth), since
/// its contacts' pull-off force kc (k2 − k1)/(k2 + kc) δ_max grows with the sintered
/// δ_max = δ0/(1 − k1/k2); measured 130–139 against 17 (N = 500), asked ≥ 2×. The
/// series carry the temperature the stages set.
#[test]
fn sintering_densifies_faster_at_higher_pressure_and_strengthens() {
    let [high, low, cold]: [Outcome; 3] = std::thread::scope(|s| {
        let runs = [(100.0, true), (10.0, true), (100.0, false)];
        let handles: Vec<_> = runs
            .iter()
            .map(|&(p, t)| s.spawn(move || sintering(p, t)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap())
            .collect::<Vec<_>>()
            .try_into()
            .ok()
            .unwrap()
    });
    for o in [&high, &low, &cold] {
        let names: Vec<&str> = o.stages.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "preparation",
                "heating",
                "sintering",
                "cooling",
                "relaxation",
                "tension test"
            ]
        );
        for s in &o.stages {
            let after = s.after.as_ref().expect("each stage reports its end state");
            assert!(
                after.volume_fraction > 0.5 && after.coordination > 3.0,
                "{s:?}"
            );
        }
    }
    let temperatures: Vec<f64> = (1..=5)
        .map(|k| {
            high.rows
                .iter()
                .rfind(|r| r.stage == k)
                .unwrap()
                .temperature
        })
        .collect();
    assert_eq!(temperatures, [0.6, 1.0, 0.3, 0.3, 0.3]);
    let (rise_high, rise_low, rise_cold) = (phi_rise(&high), phi_rise(&low), phi_rise(&cold));
    eprintln!(
        "Δφ in sintering: p = 100 {rise_high:e}, p = 10 {rise_low:e}, unsintered {rise_cold:e}"
    );
    assert!(rise_low > 1e-4, "density rises at p = 10: {rise_low}");
    assert!(
        rise_high > 3.0 * rise_low,
        "faster at p = 100: {rise_high} vs {rise_low}"
    );
    assert!(
        rise_cold.abs() < 0.1 * rise_high,
        "no densification at room temperature: {rise_cold}"
    );
    let (sintered, unsintered) = (
        strength(&high, "tension test"),
        strength(&cold, "tension test"),
    );
    eprintln!("tensile strength: sintered {sintered}, unsintered {unsintered}");
    assert!(unsintered > 0.0, "the adhesive sample has some strength");
    assert!(
        sintered > 2.0 * unsintered,
        "sintered {sintered} vs unsintered {unsintered}"
    );
}
