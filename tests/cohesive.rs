//! The lecture's cohesive element tests (issue 12): uniaxial compression–tension of an
//! adhesive sample (`data/scenes/uniaxial_tension.toml`) and the sintering sequence
//! (`data/scenes/sintering.toml`), run as shipped but with N = 250 spheres started from
//! a packing prepared once (`preparation.load`) to fit CI (2 cores, 150 s in all). Each
//! test states the physics it checks and where its tolerance comes from.

mod common;
use common::repo;

use grainlaw::cli::run::{run_scene, Outcome};
use grainlaw::driver::experiment::{Row, StageReport};
use grainlaw::outputs::series;
use grainlaw::scene::{Path as LoadPath, Scene, Stage};
use grainlaw_rve::contact::{NormalSpec, TangentialSpec};
use std::path::PathBuf;
use std::sync::OnceLock;

const COUNT: usize = 250;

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
/// tension. Measured: 22.5, 37.4, 58.8 (N = 250) and 27.4, 51.7, 79.5 (N = 500), a rise
/// of 55–90 % per doubling of kc; a strict rise of at least 10 % per step is asked, above
/// the scatter between samples and sizes and far below the rise.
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
/// Measured 0.067 (N = 250), 0.02–0.06 (N = 500), against 22–27 for kc/k1 = 0.5; asked below 1 % of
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
/// p = 100 than at p = 10 for networks of about the same geometry. Measured Δφ = 0.0097
/// and 0.0010 (N = 250, ratio 9.3), 0.0102 and 0.0011 (N = 500), and 7e-8 for the
/// unsintered run; asked: a rise at p = 10 above 1e-4 (ten times the unsintered drift),
/// a ratio above 3, which a rate not proportional to the force (or no sintering)
/// misses, and no rise at room temperature (below a tenth of the sintered one). (2) The sintered sample is stronger in tension
/// than the same sequence at room temperature (η(0.3)/η(1) = e^11.7: no growth), since
/// its contacts' pull-off force kc (k2 − k1)/(k2 + kc) δ_max grows with the sintered
/// δ_max = δ0/(1 − k1/k2); measured 144 against 17.5 (N = 250), 138 against 17 (N = 500),
/// asked ≥ 2×. The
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

/// A row of the plot: strain, σ_zz, coordination, adhesive fraction, stage.
type Point = (f64, f64, f64, f64, usize);

/// Writes `docs/tension.png` (or `$GRAINLAW_TENSION_PNG`): the compression–tension cycle
/// of `data/scenes/uniaxial_tension.toml` as shipped (N = 500) for kc/k1 = 0, 0.5, 1, 2,
/// σ_zz against ε_zz from the prepared state, the tensile branch enlarged, and the
/// coordination and adhesive fraction on the tensile branch; every output row a marker,
/// axes and units from `outputs::plot`. Not a check (ignored):
/// `cargo test --release -p grainlaw --test cohesive -- --ignored tension_plot`.
#[test]
#[ignore]
fn tension_plot() {
    use grainlaw::outputs::plot::{self, Axis};
    use grainlaw::scene::Dim;
    use plotters::prelude::*;
    let kcs = [0.0, 2.5e4, 5e4, 1e5];
    let units = load_scene("uniaxial_tension").units;
    let runs: Vec<Outcome> = std::thread::scope(|s| {
        let handles: Vec<_> = kcs
            .iter()
            .map(|&kc| {
                s.spawn(move || {
                    let mut scene = load_scene("uniaxial_tension");
                    if let NormalSpec::Hysteretic(h) = &mut scene.contact.normal {
                        h.adhesion_stiffness = kc;
                    }
                    scene.output.plot = false;
                    let out = temp(&format!("plot_{kc}"));
                    let o = run_scene(&scene, &out, true, Some(1)).unwrap();
                    let _ = std::fs::remove_dir_all(&out);
                    o
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let path = std::env::var("GRAINLAW_TENSION_PNG")
        .map(PathBuf::from)
        .unwrap_or_else(|_| repo("docs/tension.png"));
    plot::font().unwrap();
    let root = BitMapBackend::new(&path, (1620, 470)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let (plots, legend) = root.split_horizontally(1320);
    let (plots, note) = plots.split_vertically(440);
    let panels = plots.split_evenly((1, 3));
    // (ε_zz, σ_zz, coordination, adhesive fraction) from the prepared state.
    let curves: Vec<Vec<Point>> = runs
        .iter()
        .map(|o| {
            let e0 = o.rows[0].strain[(2, 2)];
            o.rows
                .iter()
                .filter(|r| r.stage > 0)
                .map(|r| {
                    let t = &r.tensors;
                    (
                        r.strain[(2, 2)] - e0,
                        t.stress[(2, 2)],
                        t.coordination,
                        r.adhesive_fraction,
                        r.stage,
                    )
                })
                .collect()
        })
        .collect();
    let tensile = |c: &[Point]| -> Vec<Point> {
        // Strain from the start of the tension stage.
        let t: Vec<_> = c.iter().copied().filter(|p| p.4 == 3).collect();
        let e0 = t.first().map_or(0.0, |p| p.0);
        t.into_iter()
            .map(|p| (p.0 - e0, p.1, p.2, p.3, p.4))
            .collect()
    };
    // Per panel and run, the marker series: (points, filled circle or triangle).
    type Markers = Vec<(Vec<(f64, f64)>, bool)>;
    let draw =
        |area: &plot::Area, title: &str, x: Axis, y: Axis, pick: &dyn Fn(&[Point]) -> Markers| {
            let sets: Vec<Markers> = curves.iter().map(|c| pick(c)).collect();
            let all = || sets.iter().flatten().flat_map(|(p, _)| p.iter().copied());
            let xs = plot::axis_range(all().map(|p| p.0).chain([0.0]), 0.03);
            let ys = plot::axis_range(all().map(|p| p.1).chain([0.0]), 0.05);
            let mut chart = plot::chart(area, title, &x, &y, (xs, ys), &units, false).unwrap();
            for (k, set) in sets.iter().enumerate() {
                let c = plot::colour(k);
                for (points, filled) in set {
                    if *filled {
                        chart
                            .draw_series(points.iter().map(|&p| Circle::new(p, 2, c.filled())))
                            .unwrap();
                    } else {
                        chart
                            .draw_series(
                                points
                                    .iter()
                                    .map(|&p| TriangleMarker::new(p, 3, c.stroke_width(1))),
                            )
                            .unwrap();
                    }
                }
            }
        };
    draw(
        &panels[0],
        "compression, unloading, tension",
        Axis::new("axial strain ε_zz from the prepared state", Dim::One),
        Axis::new("axial stress σ_zz, tension positive", Dim::Stress),
        &|c| vec![(c.iter().map(|p| (p.0, p.1)).collect(), true)],
    );
    draw(
        &panels[1],
        "the tensile branch",
        Axis::new("axial strain from the start of tension", Dim::One),
        Axis::new("axial stress σ_zz", Dim::Stress),
        &|c| vec![(tensile(c).iter().map(|p| (p.0, p.1)).collect(), true)],
    );
    draw(
        &panels[2],
        "contact network in tension",
        Axis::new("axial strain from the start of tension", Dim::One),
        Axis::new("coordination ●, 10 × adhesive fraction ▲", Dim::One),
        &|c| {
            let t = tensile(c);
            vec![
                (t.iter().map(|p| (p.0, p.2)).collect(), true),
                (t.iter().map(|p| (p.0, 10.0 * p.3)).collect(), false),
            ]
        },
    );
    if let Some(n) = units.note(&[Dim::Stress]) {
        plot::text(&note, &n, 12, 4, plot::TICK_FONT).unwrap();
    }
    let text = |s: &str, x: i32, y: i32, size: u32| plot::text(&legend, s, x, y, size).unwrap();
    text("adhesion kc/k1", 12, 40, 16);
    for (k, (kc, o)) in kcs.iter().zip(&runs).enumerate() {
        let y = 70 + 26 * k as i32;
        legend
            .draw(&Circle::new((26, y + 8), 4, plot::colour(k).filled()))
            .unwrap();
        let s = o.stages[3].tensile_strength.unwrap();
        let unit = units.symbol(Dim::Stress);
        text(&format!("{} (strength {s:.1} {unit})", kc / 5e4), 48, y, 14);
    }
    for (i, line) in [
        "DEM: one marker per output row",
        "hysteretic law, k1/k2 = 1/2,",
        "μ = 0.5, N = 500, p0 = 100 σ₀;",
        "k1 = 5e4 f₀/l₀, mean d = 1 l₀",
        "tension: σ_xx = σ_yy = 0,",
        "until failure (σ_1 < ½ peak)",
    ]
    .iter()
    .enumerate()
    {
        text(line, 12, 200 + 20 * i as i32, 13);
    }
    root.present().unwrap();
    eprintln!("wrote {}", path.display());
}
