//! `grainlaw accuracy` on a reduced report: 50 and 200 spheres, three time steps, a
//! short compression, the collision set at the same steps. It checks the two
//! convergence laws the report rests on, and that bad input is refused. About 20 s on
//! 2 cores.

use grainlaw::studies::accuracy::{analyse, run_accuracy, write, AccuracyFile, Analysis, Line};
use std::path::PathBuf;
use std::sync::OnceLock;

/// The reduced report: N = 50 (default) and 200, dt = t_c/10, t_c/20, t_c/40 at N = 50,
/// 8 seeds, a compression to 5 % at I = 1e-3.
const REDUCED: &str = r#"
seed = 1

[particles]
count = 50
radius = 0.5
size_ratio = 1.5

[contact.normal]
model = "linear"
stiffness = 1e5
restitution = 0.5

[contact.tangential]
model = "coulomb"
friction = 0.5

[preparation]
pressure = 100.0
rate = 1e-2

[accuracy]
seeds = 8
strain = 0.05
steps_per_contact = [10, 20, 40]
particles = [50, 200]

[accuracy.default]
steps_per_contact = 20
inertial_number = 1e-3

[accuracy.collision]
phases = 8
"#;

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainlaw_accuracy_test_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The reduced report, run once for all the tests of this file.
fn report() -> &'static (AccuracyFile, Analysis, PathBuf) {
    static R: OnceLock<(AccuracyFile, Analysis, PathBuf)> = OnceLock::new();
    R.get_or_init(|| {
        let file = AccuracyFile::from_toml(REDUCED).expect("the reduced file is valid");
        let out = out_dir();
        let outcome = run_accuracy(&file, Some(2), true, &out.join("packings"))
            .expect("the reduced report runs");
        assert!(
            outcome.runs.iter().all(|r| r.failed.is_none()),
            "{:?}",
            outcome.warnings
        );
        write(&file, &outcome, 0.05, &out).expect("the outputs are written");
        (file.clone(), analyse(&file, &outcome), out)
    })
}

fn lines<'a>(a: &'a Analysis, knob: &str, quantity: &str) -> Vec<&'a Line> {
    let mut v: Vec<&Line> = a
        .lines
        .iter()
        .filter(|l| l.knob == knob && l.quantity == quantity)
        .collect();
    v.sort_by(|x, y| {
        x.knob_value
            .parse::<f64>()
            .unwrap()
            .total_cmp(&y.knob_value.parse().unwrap())
    });
    v
}

/// Velocity Verlet integrates the linear spring-dashpot to second order: the
/// restitution's error against the closed form e = exp(−η t_c) falls fourfold when dt
/// halves (tests/collisions.rs pins the same law per onset phase). Here the error is
/// the report's discretisation error, the mean over 8 onset phases less the closed
/// form, at t_c/10, t_c/20, t_c/40. Bounds: 4 within a factor √2 either way, which
/// excludes first order (2) and third order (8); measured 3.95 and 4.07.
#[test]
fn collision_error_falls_as_dt_squared() {
    let (_, a, _) = report();
    let r = lines(a, "steps_per_contact", "collision_restitution");
    assert_eq!(r.len(), 3, "one line per time step");
    for l in &r {
        assert_eq!(l.reference_error, 0.0, "the reference is the closed form");
        assert!(
            (l.reference - 0.5).abs() < 1e-12,
            "e = 0.5: {}",
            l.reference
        );
    }
    let e: Vec<f64> = r.iter().map(|l| l.discretisation_error.abs()).collect();
    for k in 0..2 {
        let ratio = e[k] / e[k + 1];
        assert!(
            (4.0 / 2f64.sqrt()..=4.0 * 2f64.sqrt()).contains(&ratio),
            "restitution error {e:?}: ratio {ratio} between t_c/{} and t_c/{}",
            r[k].knob_value,
            r[k + 1].knob_value
        );
    }
    // The phase spread (the statistical part) is an O(dt²) effect too: it falls.
    assert!(r[0].statistical_error > r[2].statistical_error, "{r:?}");
}

/// The seed-to-seed spread of q/p falls as 1/√N: the stress is a volume average of
/// contact contributions correlated over a few diameters, so its variance goes as
/// 1/N (central limit), and the standard error over the same number of seeds too.
/// From N = 50 to 200 the standard error should halve. With 8 seeds each standard
/// error is itself uncertain: the ratio of two of them (√F with 7 and 7 degrees of
/// freedom) lies within a factor 2.2 of its true value 95 % of the time, so the
/// measured ratio must lie in [2/2.2, 2 × 2.2] for peak and residual q/p alike, and
/// its geometric mean over the two above 1 (the error falls). Measured 1.7 (peak) and
/// 1.9 (residual). A trial to 2 % strain at I = 1e-2 (q/p still rising) gave 0.96 and
/// 1.2: the spread there is not yet the 1/√N of a settled state, so the test runs to
/// 5 %.
#[test]
fn statistical_error_of_q_over_p_falls_as_one_over_root_n() {
    let (_, a, _) = report();
    let mut product = 1.0;
    for q in ["peak_stress_ratio", "residual_stress_ratio"] {
        let l = lines(a, "particles", q);
        assert_eq!(l.len(), 2);
        assert!(l.iter().all(|x| x.seeds == 8 && x.failed == 0), "{l:?}");
        let ratio = l[0].statistical_error / l[1].statistical_error;
        assert!(
            (2.0 / 2.2..=2.0 * 2.2).contains(&ratio),
            "{q}: standard error {} at N = 50, {} at N = 200: ratio {ratio}, 1/√N says 2",
            l[0].statistical_error,
            l[1].statistical_error
        );
        product *= ratio;
    }
    assert!(
        product.sqrt() > 1.0,
        "geometric mean ratio {}",
        product.sqrt()
    );
}

/// The outputs: `accuracy.csv` with its columns, one row per setting and quantity
/// (element quantities for every knob value, the collision's for every time step);
/// `pareto.png`; the packings every setting started from.
#[test]
fn the_report_writes_its_csv_plot_and_packings() {
    let (file, a, out) = report();
    let csv = std::fs::read_to_string(out.join("accuracy.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(
        header,
        "knob,knob_value,default,quantity,seeds,value,reference,reference_error,\
         discretisation_error,statistical_error,relative_error,particle_steps,wall_s,core_s"
    );
    // 3 time steps and 2 sizes, 5 element quantities each, and 2 collision quantities
    // per time step.
    assert_eq!(csv.lines().count() - 1, (3 + 2) * 5 + 3 * 2);
    assert_eq!(a.lines.len(), (3 + 2) * 5 + 3 * 2);
    assert!(out.join("pareto.png").metadata().unwrap().len() > 10_000);
    for n in [50, 200] {
        for k in 0..file.seeds {
            let p = out.join(format!("packings/N{n}_seed{}.data", file.seed(k)));
            assert!(p.exists(), "{}", p.display());
        }
    }
    // The reference combines the two knobs' converged ends: t_c/40 at N = 50 and
    // t_c/20 at N = 200, less the default once; every q/p line carries it.
    let def = a.default_point().expect("the default is a point");
    assert_eq!(def.setting.particles, 50);
    assert!(def.cost.particle_steps > 0.0 && def.cost.core_s > 0.0);
}

/// Bad input is refused before anything runs, naming the field, value and range.
#[test]
fn bad_accuracy_files_are_refused_with_the_field() {
    let cases = [
        ("seeds = 8", "seeds = 1", "accuracy.seeds"),
        (
            "steps_per_contact = [10, 20, 40]",
            "steps_per_contact = [5, 20, 40]",
            "accuracy.steps_per_contact[]",
        ),
        (
            "steps_per_contact = [10, 20, 40]",
            "steps_per_contact = [10, 40]",
            "a list holding the default steps_per_contact = 20",
        ),
        (
            "particles = [50, 200]",
            "particles = [50, 50]",
            "each value once",
        ),
        (
            "inertial_number = 1e-3",
            "inertial_number = 0.5",
            "accuracy.default.inertial_number",
        ),
        ("strain = 0.05", "strain = -0.05", "accuracy.strain"),
        (
            "pressure = 100.0",
            "volume_fraction = 0.6",
            "prepares by pressure",
        ),
        ("phases = 8", "phases = 1", "accuracy.collision.phases"),
        ("seeds = 8", "seeds = 8\nsteps = 3", "unknown field"),
    ];
    for (from, to, why) in cases {
        assert!(REDUCED.contains(from), "{from}");
        let text = REDUCED.replacen(from, to, 1);
        let e = AccuracyFile::from_toml(&text).expect_err(to);
        assert!(e.contains(why), "{to}: {e}");
    }
    let staged = format!("{REDUCED}\n[[stage]]\npath = \"triaxial\"\n");
    assert!(AccuracyFile::from_toml(&staged)
        .unwrap_err()
        .contains("[[stage]] is not used"));
}
