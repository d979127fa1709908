//! Energy bookkeeping with every law: in a closed periodic cell (no imposed
//! deformation, so no input work) a dense, agitated packing keeps
//! K + E + Σ D = K0 + E0, where K is the kinetic energy (translation and rotation), E
//! the energy the contacts store ([`Rve::elastic_energy`]) and D the dissipation each
//! part of the law reports by mechanism ([`Rve::dissipation`]): dashpots, plastic flow
//! of the hysteretic and sintering laws, Coulomb sliding, rolling and torsion slip.
//!
//! Each channel is the part's own account: the work of its force, trapezoid between
//! the step's two ends over the step's displacement as the velocity-Verlet kicks give
//! it (a dashpot: γ v_{n+1/2}² dt, γ averaged over the step), less the change of the
//! energy it stores; not the remainder of a balance, so the balance is a test. It
//! closes to the integrator's O(dt²) (the branch switches of the hysteretic law and the
//! slip onsets of the Coulomb limits are kinks where the trapezoid is first order in
//! the step, but they are few). Where a law with a dashpot touches or parts inside a
//! step the force is discontinuous within the step, and there the kernel books the
//! work the leapfrog did less the stored energy's change (`system/forces.rs`), the
//! difference from the parts' accounts as viscous; a law without a dashpot is not
//! booked there, so its balance tests the accounts alone.
//!
//! The test prints the relative error at t_c/50 (the default), t_c/200, t_c/800,
//! t_c/3200 and t_c/12800, and asserts second order over the first four (a factor > 10
//! per factor 4 in dt; exact second order is 16, measured 15–17; the last is near
//! round-off for some laws) and ≤ 1e-6 at t_c/12800 (at t_c/3200 the figures are
//! 7e-8 … 4e-7, and 1.2e-6 for the Hertz spring-dashpot, whose collisions at the
//! agitation speed are shorter than the t_c of the time step's reference speed).
//!
//! Before the dashpots' accounts took the half-step velocity (they took γ v_{n+1}² dt)
//! the linear dashpot with a damped Coulomb spring was first order (2.2e-3, 4.8e-4,
//! 1.1e-4, 2.9e-5 at t_c/50 … t_c/3200): the difference, (dt/2) d(γv²)/dt per step,
//! sums to (dt/2) γ v² at the end of a dashpot's action, and a tangential dashpot
//! held at a zero Coulomb limit (the attractive end of a damped collision) ends
//! without its force jumping, so no impulse correction made up for it. The Hertz
//! dashpot, γ ∝ δ^{1/4}, was below second order (8.4e-3 … 6.8e-5) with γ taken at the
//! end of the step, whose midpoint error γ's unbounded derivative at touching makes
//! first order.
//!
//! The same packings check the contact virial the force pass sums
//! ([`Options::virial`]) against the one `stress_parts` sums at the positions in a pass
//! of its own (`virial: false`), step by step, on one thread and on two.

use grainlaw_rve::cell::Cell;
use grainlaw_rve::contact::normal::hysteretic::HystereticSpec;
use grainlaw_rve::contact::normal::sinter::SinterSpec;
use grainlaw_rve::contact::torque::rolling::RollingSpringSpec;
use grainlaw_rve::contact::torque::torsion::TorsionSpringSpec;
use grainlaw_rve::contact::torque::ResistanceSpec;
use grainlaw_rve::contact::{
    ContactSpec, CoulombSpec, Dissipation, HertzSpec, LinearSpec, MeanPair, NormalSpec,
    RollingSpec, TangentialSpec, TorsionSpec,
};
use grainlaw_rve::particles::Particles;
use grainlaw_rve::{Options, Rve, TimeStepPolicy};
use nalgebra::Vector3;

const R: f64 = 0.5;
const DENSITY: f64 = 6.0 / std::f64::consts::PI; // m = 1 at r = R

/// A uniform deviate from a fixed linear congruential sequence (the test needs the
/// same packing every run, not good randomness).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    fn vector(&mut self) -> Vector3<f64> {
        Vector3::new(self.next(), self.next(), self.next())
    }
}

/// 4×4×4 spheres of radii 0.45–0.55 on a cubic lattice of pitch 0.97 (overlaps of a
/// few per cent, some pairs apart), jittered, with random velocities and spins: a
/// dense packing whose contacts load, unload, slide, roll, open and close.
fn agitated(spec: &ContactSpec, steps_per_contact: f64, speed: f64) -> Box<dyn Rve> {
    agitated_with(spec, steps_per_contact, speed, Options::default())
}

/// [`agitated`] with the engine's `options` (its time step policy set here).
fn agitated_with(
    spec: &ContactSpec,
    steps_per_contact: f64,
    speed: f64,
    options: Options,
) -> Box<dyn Rve> {
    let mut rng = Lcg(7);
    let pitch = 0.97;
    let mut p = Particles::default();
    for ix in 0..4 {
        for iy in 0..4 {
            for iz in 0..4 {
                let x = Vector3::new(ix as f64, iy as f64, iz as f64).add_scalar(0.5) * pitch
                    + rng.vector() * 0.02;
                p.push(x, R * (1.0 + 0.2 * rng.next()), DENSITY);
            }
        }
    }
    for k in 0..p.len() {
        p.v[k] = rng.vector() * speed;
        p.w[k] = rng.vector() * (2.0 * speed / R);
    }
    let side = 4.0 * pitch;
    let cell = Cell::orthogonal(side, side, side).unwrap();
    let options = Options {
        time_step: TimeStepPolicy {
            steps_per_contact,
            ..TimeStepPolicy::default()
        },
        ..options
    };
    let pair = MeanPair::of_spheres(R, DENSITY);
    spec.build(&pair).unwrap().system(p, cell, options).unwrap()
}

/// |K + E + Σ D − (K0 + E0)| / (K0 + E0) after `contact_times` t_c, and the
/// dissipation by channel.
fn balance(spec: &ContactSpec, steps_per_contact: f64, speed: f64) -> (f64, Dissipation) {
    let mut sys = agitated(spec, steps_per_contact, speed);
    let start = sys.kinetic_energy() + sys.elastic_energy();
    let steps = (20.0 * steps_per_contact) as u64;
    sys.run(steps).unwrap();
    let d = sys.dissipation();
    let end = sys.kinetic_energy() + sys.elastic_energy() + d.total();
    ((end - start).abs() / start, d)
}

fn resistance(friction: f64) -> ResistanceSpec {
    ResistanceSpec {
        friction,
        stiffness_ratio: 2.0 / 7.0,
        damping_ratio: 0.3,
    }
}

/// μ_s 0.4, μ_d 0.3 with a tangential dashpot (γ_t = 0.3 γ_n).
fn damped_coulomb() -> TangentialSpec {
    TangentialSpec::Coulomb(CoulombSpec {
        friction: 0.4,
        dynamic_friction: Some(0.3),
        damping_ratio: 0.3,
        ..CoulombSpec::default()
    })
}

fn coulomb() -> TangentialSpec {
    TangentialSpec::Coulomb(CoulombSpec {
        friction: 0.4,
        dynamic_friction: Some(0.3),
        ..CoulombSpec::default()
    })
}

/// Every normal law with the parts that dissipate through it.
fn laws() -> Vec<(&'static str, ContactSpec, [bool; 5])> {
    let full = |normal| ContactSpec {
        normal,
        tangential: coulomb(),
        rolling: RollingSpec::Coulomb(RollingSpringSpec(resistance(0.05))),
        torsion: TorsionSpec::Coulomb(TorsionSpringSpec(resistance(0.05))),
    };
    let full_damped = |normal| ContactSpec {
        normal,
        tangential: damped_coulomb(),
        rolling: RollingSpec::Coulomb(RollingSpringSpec(resistance(0.05))),
        torsion: TorsionSpec::Coulomb(TorsionSpringSpec(resistance(0.05))),
    };
    let hysteretic = HystereticSpec {
        loading_stiffness: 5e4,
        unloading_stiffness: 1e5,
        adhesion_stiffness: 2e4,
        plastic_flow_depth: Some(0.05),
        ..HystereticSpec::default()
    };
    vec![
        (
            "linear + coulomb + rolling + torsion",
            full(NormalSpec::Linear(LinearSpec {
                stiffness: Some(1e5),
                restitution: Some(1.0),
                ..LinearSpec::default()
            })),
            [false, false, true, true, true],
        ),
        (
            "linear spring-dashpot",
            ContactSpec {
                normal: NormalSpec::Linear(LinearSpec {
                    stiffness: Some(1e5),
                    restitution: Some(0.7),
                    ..LinearSpec::default()
                }),
                tangential: TangentialSpec::None(Default::default()),
                ..ContactSpec::default()
            },
            [true, false, false, false, false],
        ),
        (
            "hertz + coulomb",
            ContactSpec {
                normal: NormalSpec::Hertz(HertzSpec {
                    youngs: 3e6,
                    poisson: 0.3,
                    restitution: 1.0,
                }),
                tangential: coulomb(),
                ..ContactSpec::default()
            },
            [false, false, true, false, false],
        ),
        (
            "hysteretic adhesive + coulomb + rolling + torsion",
            full(NormalSpec::Hysteretic(hysteretic.clone())),
            [false, true, true, true, true],
        ),
        (
            "hysteretic with long-range attraction + coulomb",
            ContactSpec {
                normal: NormalSpec::Hysteretic(HystereticSpec {
                    attraction_force: 50.0,
                    attraction_range: 0.02,
                    ..hysteretic
                }),
                tangential: coulomb(),
                ..ContactSpec::default()
            },
            [false, true, true, false, false],
        ),
        (
            "linear spring-dashpot + damped coulomb, rolling and torsion",
            ContactSpec {
                normal: NormalSpec::Linear(LinearSpec {
                    stiffness: Some(1e5),
                    restitution: Some(0.7),
                    ..LinearSpec::default()
                }),
                tangential: damped_coulomb(),
                rolling: RollingSpec::Coulomb(RollingSpringSpec(resistance(0.05))),
                torsion: TorsionSpec::Coulomb(TorsionSpringSpec(resistance(0.05))),
            },
            [true, false, true, true, true],
        ),
        (
            "hertz spring-dashpot + damped coulomb",
            ContactSpec {
                normal: NormalSpec::Hertz(HertzSpec {
                    youngs: 3e6,
                    poisson: 0.3,
                    restitution: 0.7,
                }),
                tangential: damped_coulomb(),
                ..ContactSpec::default()
            },
            [true, false, true, false, false],
        ),
        (
            "hysteretic with a dashpot + damped coulomb, rolling and torsion",
            full_damped(NormalSpec::Hysteretic(HystereticSpec {
                damping: Some(20.0),
                ..hysteretic.clone()
            })),
            [true, true, true, true, true],
        ),
        (
            "sinter + coulomb",
            ContactSpec {
                normal: NormalSpec::Sinter(SinterSpec {
                    viscosity: 1e5,
                    ..SinterSpec::default()
                }),
                tangential: coulomb(),
                ..ContactSpec::default()
            },
            [false, true, true, false, false],
        ),
    ]
}

/// The resolutions of the convergence study, in steps per contact time.
const RESOLUTIONS: [f64; 5] = [50.0, 200.0, 800.0, 3200.0, 12800.0];

fn report(name: &str, spec: &ContactSpec) -> ([f64; 5], Dissipation) {
    let mut errors = [0.0; 5];
    let mut last = Dissipation::default();
    for (e, n) in errors.iter_mut().zip(RESOLUTIONS) {
        (*e, last) = balance(spec, n, 3.0);
    }
    let figures: Vec<String> = errors
        .iter()
        .zip(RESOLUTIONS)
        .map(|(e, n)| format!("{e:.2e} at t_c/{n}"))
        .collect();
    eprintln!(
        "{name}: |K + E + D − (K0 + E0)| / (K0 + E0) = {}; dissipated {:?} ({:?})",
        figures.join(", "),
        last.channels(),
        Dissipation::NAMES
    );
    (errors, last)
}

#[test]
fn the_energy_balance_closes_with_every_law() {
    for (name, spec, active) in laws() {
        let (errors, d) = report(name, &spec);
        // Every part that can dissipate in this scene did: the channels are wired.
        for ((channel, on), value) in Dissipation::NAMES.iter().zip(active).zip(d.channels()) {
            if on && channel == &"sliding" && name.contains("damped") {
                // With a tangential dashpot the spring is reset so that spring and
                // dashpot together give the Coulomb limit (LAMMPS', MercuryDPM's
                // convention); where the dashpot alone exceeds it the spring is pushed
                // back and its account is negative. Viscous + sliding is the
                // tangential dissipation.
                assert!(value != 0.0, "{name}: {channel} = {value}");
            } else if on {
                assert!(value > 0.0, "{name}: {channel} = {value}");
            } else {
                assert_eq!(value, 0.0, "{name}: {channel}");
            }
        }
        assert!(errors[4] <= 1e-6, "{name}: {:e} at t_c/12800", errors[4]);
        for k in 0..3 {
            assert!(
                errors[k] > 10.0 * errors[k + 1] || errors[k] < 1e-8,
                "{name}: second order: {errors:?}"
            );
        }
    }
}

/// The virial the force pass sums is the one summed at the positions, in the same
/// blocks and order: bit for bit where no position correction moved a particle after
/// the forces were evaluated, that is with every law whose force does not jump at
/// touching. Where it jumps (a dashpot with a force at δ = 0) the leapfrog's position
/// corrections of the touching and parting pairs, J/m (θ dt)²/2 with θ ≤ 1, come after
/// the pass, and move every contact of those particles. In this scene J ≈ γ v with
/// γ ≈ 45 (e = 0.7, k = 1e5, m = 1) and v up to about 6, dt = t_c/50 ≈ 1.4e-4: a branch
/// vector moves by at most 2 · J dt²/(2m) ≈ 5e-6 of d. Σ |l| |f| is at most three times
/// the largest diagonal component of the sum (repulsive, mostly normal forces), so the
/// two sums can differ by no more than about 1.5e-5 of it if every particle were
/// corrected at once; 1e-5 is asserted, and a few particles per step are corrected
/// (the printed figures). Two threads with every pass shared out give the pass's sum
/// bit for bit (these 64 spheres are one segment of the pair list: the sums across
/// segments are tests/periodic.rs').
#[test]
fn the_virial_of_the_force_pass_is_the_one_at_the_positions() {
    let options = |virial| Options {
        virial,
        ..Options::default()
    };
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for (name, spec, active) in laws() {
        let mut pass = agitated_with(&spec, 50.0, 3.0, options(true));
        let mut own = agitated_with(&spec, 50.0, 3.0, options(false));
        let mut shared = agitated_with(
            &spec,
            50.0,
            3.0,
            Options {
                parallel_min_pairs: 0,
                ..options(true)
            },
        );
        let (mut worst, mut differing) = (0.0f64, 0);
        for step in 0..=1000 {
            let (a, _) = pass.stress_parts();
            let (b, _) = own.stress_parts();
            let (c, _) = two.install(|| shared.stress_parts());
            assert_eq!(a, c, "{name}: 1 and 2 threads differ at step {step}");
            if a != b {
                differing += 1;
                worst = worst.max((a - b).amax() / a.amax());
            }
            pass.step().unwrap();
            own.step().unwrap();
            two.install(|| shared.step()).unwrap();
        }
        eprintln!(
            "{name}: the pass's virial differs from the one at the positions on {differing} \
             of 1001 steps, by at most {worst:.1e} of the largest component"
        );
        let dashpot = active[0];
        assert!(
            differing == 0 || dashpot,
            "{name}: no force jumps at touching, yet the sums differ on {differing} steps"
        );
        assert!(worst <= 1e-5, "{name}: differs by {worst:e}");
    }
}
