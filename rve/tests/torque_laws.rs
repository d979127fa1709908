//! Rolling and torsion resistance through the engine, against the closed form of a
//! spring–dashpot, and their objectivity.
//!
//! The set-up: four equal spheres in a periodic chain along x, each overlapping its two
//! neighbours by δ (normal forces balance by symmetry, so the chain stays put), spun
//! with alternating signs, ω_k = (−1)^k Ω e. About z (e ⊥ n) the contact points do not
//! slide (n × (a ω_i + a ω_j) = 0) but roll, v_r = a12 n × (ω_i − ω_j); about x (e = n)
//! they twist, v_o = a12 n·(ω_i − ω_j). Each sphere feels two equal contacts, so with u
//! the spring and I = (2/5) m r² the moment of inertia, I dΩ/dt = 2 a12 f and
//! du/dt = 2 a12 Ω: `u'' + (4 a12² γ/I) u' + (4 a12² k/I) u = 0`, a damped oscillator
//! whose velocity u' = 2 a12 Ω gives Ω(t)/Ω(0) = e^{−ηt} (cos ωt − (η/ω) sin ωt) with
//! 2η = 4 a12² γ/I, ω² = 4 a12² k/I − η².

use grainlaw_rve::cell::Cell;
use grainlaw_rve::contact::torque::rolling::RollingSpringSpec;
use grainlaw_rve::contact::torque::torsion::TorsionSpringSpec;
use grainlaw_rve::contact::torque::ResistanceSpec;
use grainlaw_rve::contact::{
    ContactSpec, CoulombSpec, LinearSpec, MeanPair, NormalSpec, RollingSpec, TangentialSpec,
    TorsionSpec,
};
use grainlaw_rve::particles::Particles;
use grainlaw_rve::{Options, Rve, TimeStepPolicy};
use nalgebra::Vector3;

const R: f64 = 0.5;
const DENSITY: f64 = 6.0 / std::f64::consts::PI; // m = 1
const OVERLAP: f64 = 1e-3;
const K_N: f64 = 1e5;
const GAMMA_N: f64 = 20.0;

#[derive(Clone, Copy)]
enum Axis {
    Rolling,
    Torsion,
}

fn law(axis: Axis, mu: f64, stiffness_ratio: f64, damping_ratio: f64) -> ContactSpec {
    let mut spec = ContactSpec {
        normal: NormalSpec::Linear(LinearSpec {
            stiffness: Some(K_N),
            damping: Some(GAMMA_N),
            ..LinearSpec::default()
        }),
        tangential: TangentialSpec::Coulomb(CoulombSpec::default()),
        ..ContactSpec::default()
    };
    match axis {
        Axis::Rolling => {
            spec.rolling = RollingSpec::Coulomb(RollingSpringSpec(ResistanceSpec {
                friction: mu,
                stiffness_ratio,
                damping_ratio,
            }))
        }
        Axis::Torsion => {
            spec.torsion = TorsionSpec::Coulomb(TorsionSpringSpec(ResistanceSpec {
                friction: mu,
                stiffness_ratio,
                damping_ratio,
            }))
        }
    }
    spec
}

/// The spun chain, and its first sphere's spin component along the spin axis.
fn chain(spec: &ContactSpec, axis: Axis, spin: f64, steps_per_contact: f64) -> Box<dyn Rve> {
    let pitch = 2.0 * R - OVERLAP;
    let mut p = Particles::default();
    for k in 0..4 {
        p.push(
            Vector3::new((k as f64 + 0.5) * pitch, 1.25, 1.25),
            R,
            DENSITY,
        );
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        p.w[k] = match axis {
            Axis::Rolling => Vector3::z(),
            Axis::Torsion => Vector3::x(),
        } * (sign * spin);
    }
    let cell = Cell::orthogonal(4.0 * pitch, 2.5, 2.5).unwrap();
    let options = Options {
        time_step: TimeStepPolicy {
            steps_per_contact,
            ..TimeStepPolicy::default()
        },
        sort_particles: false,
        ..Options::default()
    };
    let pair = MeanPair::of_spheres(R, DENSITY);
    spec.build(&pair).unwrap().system(p, cell, options).unwrap()
}

fn spin_of(sys: &dyn Rve, axis: Axis) -> f64 {
    let w = sys.particles().w[0];
    match axis {
        Axis::Rolling => w.z,
        Axis::Torsion => w.x,
    }
}

/// Largest |Ω(t)/Ω0 − closed form| over two periods of the resistance oscillator.
fn closed_form_error(axis: Axis, steps_per_contact: f64) -> f64 {
    let (ratio, damping_ratio) = (2.0 / 7.0, 0.5);
    let spec = law(axis, 1e12, ratio, damping_ratio);
    let mut sys = chain(&spec, axis, 1e-2, steps_per_contact);
    let a12 = R - 0.5 * OVERLAP;
    let inertia = 0.4 * 1.0 * R * R;
    let (k, gamma) = (ratio * K_N, damping_ratio * GAMMA_N);
    let eta = 2.0 * a12 * a12 * gamma / inertia;
    let w = (4.0 * a12 * a12 * k / inertia - eta * eta).sqrt();
    let periods = 2.0 * 2.0 * std::f64::consts::PI / w;
    let steps = (periods / sys.dt()).ceil() as u64;
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        sys.step().unwrap();
        let t = sys.time();
        let expected = (-eta * t).exp() * ((w * t).cos() - eta / w * (w * t).sin());
        worst = worst.max((spin_of(&*sys, axis) / 1e-2 - expected).abs());
    }
    worst
}

/// μ → ∞ (1e12): the resistance never slips and follows the damped oscillator.
/// Velocity Verlet's phase error per period is (ω dt)²/24: ω dt = 0.075 at the default
/// t_c/50 of the normal law, 0.019 at t_c/200, so over two periods the spin is off by
/// ≲ 3e-3 and ≲ 2e-4 of Ω0. Tolerances 5e-3 and 5e-4 (the 16× of second order).
#[test]
fn rolling_and_torsion_follow_the_spring_dashpot_closed_form() {
    for axis in [Axis::Rolling, Axis::Torsion] {
        let name = match axis {
            Axis::Rolling => "rolling",
            Axis::Torsion => "torsion",
        };
        let coarse = closed_form_error(axis, 50.0);
        let fine = closed_form_error(axis, 200.0);
        eprintln!(
            "{name}: largest |Ω/Ω0 − closed form| {coarse:.2e} at t_c/50, {fine:.2e} at t_c/200"
        );
        assert!(coarse < 5e-3, "{name} at t_c/50: {coarse:e}");
        assert!(fine < 5e-4, "{name} at t_c/200: {fine:e}");
    }
}

/// μ_r = μ_o = 0: a chain rolling (twisting) without sliding keeps its spin exactly (the
/// limit is zero, so the spring slips at zero force from the first step).
#[test]
fn zero_resistance_keeps_the_rolling_velocity() {
    for axis in [Axis::Rolling, Axis::Torsion] {
        let spec = law(axis, 0.0, 2.0 / 7.0, 0.5);
        let mut sys = chain(&spec, axis, 1e-2, 50.0);
        for _ in 0..2000 {
            sys.step().unwrap();
        }
        let w = spin_of(&*sys, axis);
        assert!((w - 1e-2).abs() < 1e-14, "spin {w}");
    }
}

/// A pair turning as a rigid body (ω_i = ω_j = Ω, v_i − v_j = Ω × r_ij) in the engine,
/// with sliding friction `mu`: the largest tangential force and torque over `time`.
fn rigid_rotation(mu: f64, steps_per_contact: f64, time: f64) -> (f64, f64) {
    let mut spec = law(Axis::Rolling, 0.5, 2.0 / 7.0, 0.5);
    spec.torsion = TorsionSpec::Coulomb(TorsionSpringSpec::default());
    spec.tangential = TangentialSpec::Coulomb(CoulombSpec {
        friction: mu,
        damping_ratio: 0.5,
        ..CoulombSpec::default()
    });
    let omega = Vector3::new(0.3, -0.7, 1.1);
    let mut p = Particles::default();
    let centre = Vector3::new(5.0, 5.0, 5.0);
    let r = Vector3::new(1.0, 0.4, -0.2).normalize() * (2.0 * R - OVERLAP);
    p.push(centre + r * 0.5, R, DENSITY);
    p.push(centre - r * 0.5, R, DENSITY);
    for k in 0..2 {
        p.w[k] = omega;
        p.v[k] = omega.cross(&(p.x[k] - centre));
    }
    let cell = Cell::orthogonal(10.0, 10.0, 10.0).unwrap();
    let options = Options {
        time_step: TimeStepPolicy {
            steps_per_contact,
            ..TimeStepPolicy::default()
        },
        sort_particles: false,
        ..Options::default()
    };
    let pair = MeanPair::of_spheres(R, DENSITY);
    let mut sys = spec.build(&pair).unwrap().system(p, cell, options).unwrap();
    let (mut tangential, mut torque): (f64, f64) = (0.0, 0.0);
    while sys.time() < time {
        sys.step().unwrap();
        let p = sys.particles();
        let n = (p.x[0] - p.x[1]).normalize();
        for k in 0..2 {
            let f = p.force[k];
            tangential = tangential.max((f - n * n.dot(&f)).norm());
            torque = torque.max(p.torque[k].norm());
        }
    }
    (tangential, torque)
}

/// Objectivity of rolling and torsion: they read only ω_i − ω_j, which a rigid rotation
/// leaves exactly zero (both spheres get the same torques, here none: sliding friction
/// μ = 0, as rolling and torsion need a sliding law beside them), so the pair feels no
/// torque at all, to round-off, for as long as the contact lasts (about 5 ms, ~35
/// steps, before the unbalanced normal force opens it) — a law built on ω_i + ω_j or
/// on the spins would build k_r a |Ω| t ≈ 20 per ms here.
/// (A free pair is not a rigid rotation for long: without a centripetal force the
/// spheres move apart, and Coriolis then makes real sliding, so sliding friction is
/// left out; its objectivity is tested in tests/periodic.rs.)
#[test]
fn a_rigid_rotation_makes_no_rolling_or_torsion_torque() {
    let (tangential, torque) = rigid_rotation(0.0, 50.0, 0.02);
    assert!(
        tangential < 1e-9 && torque < 1e-9,
        "{tangential:e}, {torque:e}"
    );
}
