//! Luding's hysteretic elasto-plastic adhesive law in two-sphere collisions through the
//! engine, against the lecture's energy balance (Luding 2008, Granular Matter 10:235):
//! restitution with adhesion, the sticking threshold in kc, the velocity dependence
//! with k2(δ_max), and the plastic overlap one collision leaves.

use grainlaw_rve::collision::{collide, CollisionMeasurement, CollisionSpec};
use grainlaw_rve::contact::normal::hysteretic::HystereticSpec;
use grainlaw_rve::contact::{ClosedForm, ContactSpec, MeanPair, NormalSpec, TangentialSpec};

const R: f64 = 0.5;
const DENSITY: f64 = 6.0 / std::f64::consts::PI; // m = 1, m_red = 1/2
const K1: f64 = 5e4;

fn spec(k2: f64, kc: f64, phi_f: Option<f64>) -> ContactSpec {
    ContactSpec {
        normal: NormalSpec::Hysteretic(HystereticSpec {
            loading_stiffness: K1,
            unloading_stiffness: k2,
            adhesion_stiffness: kc,
            plastic_flow_depth: phi_f,
            ..HystereticSpec::default()
        }),
        tangential: TangentialSpec::None(Default::default()),
        ..ContactSpec::default()
    }
}

fn run(
    contact: &ContactSpec,
    speed: f64,
    dt_fraction: f64,
) -> (Result<CollisionMeasurement, String>, ClosedForm) {
    let pair = MeanPair::of_spheres(R, DENSITY);
    let law = contact.build(&pair).unwrap();
    let c = CollisionSpec {
        radius: R,
        density: DENSITY,
        normal_speed: speed,
        tangential_speed: 0.0,
        dt_fraction,
        onset_phase: 0.3,
    };
    let measured = collide(&*law, &c).map_err(|e| e.to_string());
    (
        measured,
        law.closed_form(pair.m_red, pair.r_eff, speed, 0.0),
    )
}

fn rel(a: f64, b: Option<f64>) -> f64 {
    let b = b.expect("a closed form");
    ((a - b) / b).abs()
}

/// With adhesion and a constant k2, e² = k1/k2 − kc (k2 − k1)²/(k1 k2 (k2 + kc)),
/// independent of the impact speed (every branch is linear). k2 = 2 k1, kc = k1/2:
/// e = sqrt(1/2 − 0.1) = 0.6325. The force is continuous everywhere (the adhesive
/// branch meets k2 at δ_min and goes to zero at δ = 0), so the error is second order:
/// tolerance 1e-3 at the default dt = t_c/50 (t_c = π sqrt(m/k2)), 1e-4 at t_c/200.
#[test]
fn adhesive_restitution_follows_the_energy_balance() {
    let (k2, kc) = (2.0 * K1, 0.5 * K1);
    let expected = (K1 / k2 - kc * (k2 - K1).powi(2) / (K1 * k2 * (k2 + kc))).sqrt();
    for speed in [0.3, 1.0, 3.0] {
        for (fraction, tol) in [(50.0, 1e-3), (200.0, 1e-4)] {
            let (m, cf) = run(&spec(k2, kc, None), speed, fraction);
            let m = m.unwrap();
            assert!((cf.restitution.unwrap() - expected).abs() < 1e-14);
            let err = rel(m.restitution, cf.restitution);
            assert!(
                err < tol,
                "v = {speed}, t_c/{fraction}: e = {} ({err:e})",
                m.restitution
            );
            let d0 = rel(m.zero_force_overlap, cf.zero_force_overlap);
            assert!(
                d0 < tol,
                "v = {speed}: δ0 {} ({d0:e})",
                m.zero_force_overlap
            );
        }
    }
}

/// The sticking threshold: e² ≤ 0 where kc ≥ kc* = k1²/(k2 − 2 k1) (from the balance
/// above; k2 = 5 k1: kc* = k1/3). At 0.9 kc* the spheres part with the small e of the
/// formula (0.117); at 1.1 kc* they stay stuck, which the collision reports as not
/// separating.
#[test]
fn spheres_stick_above_the_adhesion_threshold() {
    let k2 = 5.0 * K1;
    let critical = K1 * K1 / (k2 - 2.0 * K1);
    let (below, cf) = run(&spec(k2, 0.9 * critical, None), 1.0, 200.0);
    let below = below.unwrap();
    assert!(cf.restitution.unwrap() > 0.05, "closed form {cf:?}");
    let err = (below.restitution - cf.restitution.unwrap()).abs();
    assert!(
        err < 1e-3,
        "e = {} vs {:?}",
        below.restitution,
        cf.restitution
    );
    let (above, cf) = run(&spec(k2, 1.1 * critical, None), 1.0, 200.0);
    assert_eq!(cf.restitution, Some(0.0), "the closed form says it sticks");
    let err = above.expect_err("the pair sticks");
    assert!(
        err.contains("did not separate") && err.contains("sticking"),
        "{err}"
    );
}

/// k2 grows with δ_max (φ_f = 0.05 of the effective diameter 2R* = 0.5, δ* = 2 φ_f R*
/// k̂2/(k̂2 − k1) = 0.03125): softer impacts unload on a softer k2 and restitute more, e² = k1/k2(δ_max)
/// below δ* (kc = 0); above it δ_max is capped and e rises again as 1 − const/v². The
/// measured e(v) follows the closed form within 2e-3 at t_c/200 at every speed, and
/// falls from the slowest to the speed that just reaches δ*.
#[test]
fn restitution_depends_on_speed_through_k2_of_the_largest_overlap() {
    let contact = spec(5.0 * K1, 0.0, Some(0.05));
    let mut previous = f64::INFINITY;
    // δ_max = v sqrt(m/k1) = v · 3.16e-3: v = 9.9 reaches δ*.
    for speed in [1.0, 4.0, 8.0, 15.0, 30.0, 60.0] {
        let (m, cf) = run(&contact, speed, 200.0);
        let m = m.unwrap();
        let err = (m.restitution - cf.restitution.unwrap()).abs();
        assert!(
            err < 2e-3,
            "v = {speed}: e = {} vs {:?}",
            m.restitution,
            cf.restitution
        );
        let overlap = rel(m.max_overlap, cf.max_overlap);
        assert!(
            overlap < 2e-3,
            "v = {speed}: δ_max {} vs {:?}",
            m.max_overlap,
            cf.max_overlap
        );
        if speed < 9.9 {
            assert!(m.restitution < previous, "e falls with v below δ*");
            previous = m.restitution;
        }
    }
}

/// The long-range attraction −f_a (1 + δ/s_c) over the gap −δ < s_c (continuing the
/// constant −f_a the law adds in contact) is conservative: two spheres that start at
/// gap s₀ with approach speed v₀ touch with ½ m_red v² = ½ m_red v₀² + [U(−s₀) − U(0)],
/// U(δ) = −f_a (s_c + δ)²/(2 s_c), i.e. v² = v₀² + f_a (s_c² − (s_c − s₀)²)/(m_red s_c)
/// for s₀ < s_c, and the whole f_a s_c/m_red from beyond s_c (the neighbour search must
/// find the pair at the distance s_c, not at touching). Checked at the last step before
/// touching, at gap g, where v² = v₀² + f_a [(s_c − g)² − (s_c − s₀)²]/(m_red s_c) (the
/// first step in contact mixes in the repulsion). Second-order integration over ~300
/// steps of a smooth force: tolerance 1e-5 on v.
#[test]
fn long_range_attraction_pulls_pairs_in_from_a_distance() {
    use grainlaw_rve::cell::Cell;
    use grainlaw_rve::particles::Particles;
    use grainlaw_rve::Options;
    use nalgebra::Vector3;
    let (fa, sc) = (10.0, 0.05);
    let contact = ContactSpec {
        normal: NormalSpec::Hysteretic(HystereticSpec {
            loading_stiffness: K1,
            unloading_stiffness: 2.0 * K1,
            attraction_force: fa,
            attraction_range: sc,
            ..HystereticSpec::default()
        }),
        tangential: TangentialSpec::None(Default::default()),
        ..ContactSpec::default()
    };
    let pair = MeanPair::of_spheres(R, DENSITY);
    let law = contact.build(&pair).unwrap();
    for (gap, v0) in [(0.5 * sc, 0.0), (1.5 * sc, 0.2)] {
        let mut p = Particles::default();
        let c = Vector3::new(5.0, 5.0, 5.0);
        let half = Vector3::x() * (R + 0.5 * gap);
        p.push(c + half, R, DENSITY);
        p.push(c - half, R, DENSITY);
        p.v[0] = -Vector3::x() * (0.5 * v0);
        p.v[1] = Vector3::x() * (0.5 * v0);
        let cell = Cell::orthogonal(10.0, 10.0, 10.0).unwrap();
        let options = Options {
            sort_particles: false,
            ..Options::default()
        };
        let mut sys = law.system(p, cell, options).unwrap();
        if gap < sc {
            let f = sys.particles().force[0].x;
            let expected = -fa * (1.0 - gap / sc);
            assert!(
                (f - expected).abs() < 1e-12 * fa,
                "force at the gap {f} vs {expected}"
            );
        }
        let state = |s: &dyn grainlaw_rve::Rve| {
            let p = s.particles();
            (2.0 * R - (p.x[0] - p.x[1]).norm(), (p.v[1] - p.v[0]).x)
        };
        let (mut d_prev, mut v_prev) = state(&*sys);
        loop {
            sys.step().unwrap();
            let (d, v) = state(&*sys);
            if d >= 0.0 {
                break;
            }
            (d_prev, v_prev) = (d, v);
            assert!(sys.time() < 10.0, "the spheres never touched");
        }
        let (s0, g) = (gap.min(sc), -d_prev);
        let gained = fa * ((sc - g).powi(2) - (sc - s0).powi(2)) / (pair.m_red * sc);
        let expected = (v0 * v0 + gained).sqrt();
        assert!(
            ((v_prev - expected) / expected).abs() < 1e-5,
            "gap {gap}: {v_prev} at gap {g:e}, expected {expected}"
        );
    }
}
