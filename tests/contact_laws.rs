//! The contact catalogue against closed forms, through the engine: each law collides
//! two spheres (`grainlaw collide --law FILE`, the scene's `[contact]` tables) and the
//! measured duration, restitution and maximum overlap are compared with the law's
//! closed form. Each test names its formula, source and tolerance.

use clap::Parser;
use grainlaw::cli::collide::{run, CollideArgs, CollideReport};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: CollideArgs,
}

/// A collision of the law in `contact` (TOML `[contact.*]` tables) with extra flags.
fn collide(name: &str, contact: &str, flags: &str) -> CollideReport {
    let dir = std::env::temp_dir().join(format!("grainlaw_laws_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let law = dir.join("law.toml");
    std::fs::write(&law, contact).unwrap();
    let argv = ["collide", "--law", law.to_str().unwrap()]
        .into_iter()
        .chain(flags.split_whitespace());
    let cli = Cli::try_parse_from(argv).expect("valid flags");
    let r = run(&cli.args).expect("the collision runs");
    std::fs::remove_dir_all(&dir).unwrap();
    r
}

fn rel(measured: f64, analytic: Option<f64>) -> f64 {
    let a = analytic.expect("a closed form exists for this case");
    ((measured - a) / a).abs()
}

const HYSTERETIC: &str = r#"
[contact.normal]
model = "hysteretic"
loading_stiffness = 5e4
unloading_stiffness = 1e5
[contact.tangential]
model = "none"
"#;

/// Luding (2008), Walton & Braun (1986): without adhesion and with a constant k2 the
/// hysteretic law restitutes e = sqrt(k1/k2) (0.7071 for k2 = 2 k1, the lecture's
/// k1/k2 = 1/2), the overlap peaks at δ_max = v sqrt(m/k1), and the contact lasts
/// π/2 [sqrt(m/k1) + sqrt(m/k2)] + δ0/(e v) with the plastic overlap
/// δ0 = (1 − k1/k2) δ_max left open after the spheres part at zero force.
///
/// The force is continuous at touching, at δ_max (where the relative velocity
/// vanishes) and at δ0, so the integration converges at least as dt²: measured at
/// t_c/50 (t_c = π sqrt(m/k̂2), the default step) 1.2e-4 (e), 3.9e-5 (δ_max), 1.3e-4
/// (duration); at t_c/200 1.3e-6, 2.5e-6, 6.5e-6. Tolerances 5e-4 and 5e-5: a
/// first-order error (a branch switch a step late) would be ~1e-2 and ~3e-3.
#[test]
fn hysteretic_restitution_overlap_and_duration() {
    let errors = |fraction: f64| {
        let r = collide("hys", HYSTERETIC, &format!("--dt-fraction {fraction}"));
        let e = r.analytic.restitution.unwrap();
        assert!(
            (e - 0.5f64.sqrt()).abs() < 1e-15,
            "closed form e = sqrt(k1/k2)"
        );
        [
            rel(r.measured.restitution, r.analytic.restitution),
            rel(r.measured.max_overlap, r.analytic.max_overlap),
            rel(r.measured.contact_duration, r.analytic.contact_duration),
        ]
    };
    let coarse = errors(50.0);
    let fine = errors(200.0);
    for (k, what) in ["restitution", "max overlap", "duration"]
        .iter()
        .enumerate()
    {
        assert!(coarse[k] < 5e-4, "{what} at t_c/50: {:e}", coarse[k]);
        assert!(fine[k] < 5e-5, "{what} at t_c/200: {:e}", fine[k]);
    }
}

/// Issue 11, item 4: a dense packing with the adhesive law and rolling and torsion
/// resistance runs an element test (frictionless preparation to p = 100, then 1 % of
/// triaxial compression) with no NaN anywhere in the series, and 1 and 2 threads give
/// the same series bit for bit (the kernel evaluates each pair once and sums per
/// particle in a fixed order, whatever the law). At 200 spheres the kernel sums the
/// forces on one thread (below `Options::parallel_min_pairs`), so this covers the
/// driver; the parallel sum with this law is tested in tests/periodic.rs.
#[test]
fn adhesive_rolling_packing_runs_an_element_test_thread_independently() {
    use grainlaw::cli::run::run_scene;
    use grainlaw::scene::Scene;
    let scene = Scene::from_toml(
        r#"
seed = 4
[particles]
count = 200
[contact.normal]
model = "hysteretic"
loading_stiffness = 5e4
unloading_stiffness = 1e5
adhesion_stiffness = 1e4
damping_per_mass = 50.0
[contact.tangential]
model = "coulomb"
friction = 0.5
[contact.rolling]
model = "coulomb"
friction = 0.1
[contact.torsion]
model = "coulomb"
friction = 0.1
[preparation]
pressure = 100.0
[[stage]]
path = "triaxial"
rate = 1e-4
strain = 0.01
[output]
rows_per_stage = 20
plot = false
parquet = false
netcdf = false
"#,
    )
    .expect("a valid scene");
    let run = |threads: usize| {
        let out = std::env::temp_dir().join(format!(
            "grainlaw_laws_threads{threads}_{}",
            std::process::id()
        ));
        let outcome = run_scene(&scene, &out, true, Some(threads)).expect("the test runs");
        let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
        std::fs::remove_dir_all(&out).unwrap();
        (outcome, series)
    };
    let (one, series_one) = run(1);
    let (_, series_two) = run(2);
    assert!(one.rows.len() > 10, "rows were written");
    for row in &one.rows {
        let s = row.tensors.stress;
        assert!(
            s.iter().all(|x| x.is_finite()),
            "finite stress at step {}",
            row.step
        );
        assert!(
            row.tensors.p > 0.0,
            "the packing carries load at step {}",
            row.step
        );
    }
    // Every column is finite but those documented as NaN where the law has no such
    // quantity (a temperature, a plastic overlap of constant k2).
    let header: Vec<&str> = series_one.lines().next().unwrap().split(',').collect();
    for line in series_one.lines().skip(1) {
        for (name, value) in header.iter().zip(line.split(',')) {
            if !["temperature", "mean_plastic_overlap"].contains(name) {
                let v: f64 = value.parse().unwrap();
                assert!(v.is_finite(), "{name} = {value}");
            }
        }
    }
    assert_eq!(series_one, series_two, "1 and 2 threads differ");
}
