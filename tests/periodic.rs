//! The periodic deformable cell: energy and momentum conservation, contacts across
//! corners at large shear, the affine field, basis reduction, thread independence.

use grainlaw_rve::cell::Cell;
use grainlaw_rve::contact::{Composite, CoulombSpring, LinearSpringDashpot};
use grainlaw_rve::packing::Packing;
use grainlaw_rve::{Options, Particles, System, TimeStepPolicy};
use nalgebra::{Matrix3, Vector3};

fn pack_n1000() -> Packing {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/packings/pack_N1000.data.gz");
    Packing::read_lammps_data(&path).expect("the LAMMPS packing of the benchmark reads")
}

fn elastic() -> Composite<LinearSpringDashpot> {
    Composite::normal_only(LinearSpringDashpot {
        k: 1e5,
        gamma: 0.0,
        gamma_per_mass: 0.0,
    })
}

/// The benchmark's frictional law (LAMMPS gran/hooke/history: kn = 1e5, kt = 2/7 kn,
/// γn = 200, γt = 100 per unit reduced mass, μ = 0.5).
fn frictional() -> Composite<LinearSpringDashpot, CoulombSpring> {
    Composite::with_friction(
        LinearSpringDashpot {
            k: 1e5,
            gamma: 0.0,
            gamma_per_mass: 200.0,
        },
        CoulombSpring {
            k: 2.0 / 7.0 * 1e5,
            gamma: 0.0,
            gamma_per_mass: 100.0,
            mu_static: 0.5,
            mu_dynamic: 0.5,
        },
    )
}

/// Dense (φ = 0.64), polydisperse (d ∈ [0.8, 1.2]) elastic frictionless packing,
/// N = 1000, 1e5 steps. Spec: total energy within 1e-3 relative throughout, momentum
/// conserved to round-off, no secular drift.
///
/// Measured over the same simulated time (2e5 steps at t_c/50, 4e5 at t_c/100):
/// at t_c/50 the energy climbs by steps to +4.4e-4 — a secular drift; at t_c/100 it
/// stays within ±4e-5 with no trend (final −1.3e-5). The cause is the kink of the
/// linear force at touching: the leapfrog impulse of a touching or parting step falls
/// short by k v dt² (θ − ½)²/2 ≥ 0, one-signed, so the bias grows as dt² per event and
/// is visible at t_c/50 in a packing with ~3e5 contact events. This test therefore runs
/// at dt = t_c/100 (the engine's default t_c/50 is the accuracy rule for a collision,
/// tested in tests/collisions.rs) and asserts no trend: the least-squares slope over
/// the run times its length is below 1e-4 (the t_c/50 drift is 2.3e-4 per 1e5 steps),
/// and the first and last tenths agree to 1e-4. Measured here: worst 3.1e-5, trend
/// −6.0e-5, tenths −4.4e-5 — a wander that reverses over the 4e5-step run.
#[test]
fn dense_elastic_packing_conserves_energy_and_momentum() {
    let mut pack = pack_n1000();
    // Stir it: random velocities of the order of the elastic energy per particle.
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for v in pack.particles.v.iter_mut() {
        *v = Vector3::new(rnd(), rnd(), rnd()) * 0.5;
    }
    let options = Options {
        time_step: TimeStepPolicy {
            steps_per_contact: 100.0,
            ..TimeStepPolicy::default()
        },
        ..Options::default()
    };
    let mut sys = System::new(pack.particles, pack.cell, elastic(), options).unwrap();
    let p0 = sys.momentum();
    let scale: f64 = (0..sys.particles.len())
        .map(|i| sys.particles.v[i].norm() / sys.particles.inv_mass[i])
        .sum();
    let energy = |s: &System<_>| s.kinetic_energy() + s.elastic_energy();
    let e0 = energy(&sys);
    assert!(
        sys.elastic_energy() > 0.05 * e0,
        "the packing must be loaded, not a gas"
    );
    let mut series = Vec::new();
    for _ in 0..100 {
        sys.run(1000).unwrap();
        series.push((energy(&sys) - e0) / e0);
        let dp = (sys.momentum() - p0).norm();
        assert!(
            dp < 1e-12 * scale,
            "momentum drifted by {dp:e} (scale {scale:e})"
        );
    }
    let worst = series.iter().map(|e| e.abs()).fold(0.0, f64::max);
    assert!(worst < 1e-3, "energy error {worst:e}");
    let n = series.len() as f64;
    let mean_t = (n - 1.0) / 2.0;
    let mean_e = series.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (k, e) in series.iter().enumerate() {
        sxy += (k as f64 - mean_t) * (e - mean_e);
        sxx += (k as f64 - mean_t).powi(2);
    }
    let trend = sxy / sxx * n;
    assert!(trend.abs() < 1e-4, "secular trend {trend:e} over the run");
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let drift = mean(&series[90..]) - mean(&series[..10]);
    assert!(drift.abs() < 1e-4, "first vs last tenth: {drift:e}");
    eprintln!("worst {worst:e}, trend {trend:e}, tenths {drift:e}");
    assert!(
        sys.counters.rebuilds > 1,
        "the run must exercise neighbour rebuilds"
    );
}

/// Simple-shear cell `H = [[L, γL, 0], [0, L, 0], [0, 0, L]]`.
fn sheared_cell(l: f64, strain: f64) -> Cell {
    Cell::new(Matrix3::new(l, strain * l, 0.0, 0.0, l, 0.0, 0.0, 0.0, l)).unwrap()
}

/// Two spheres touching through a corner of the cell (their branch vector crosses the
/// corner), with fluctuation velocities and a shear rate, give the same force as the
/// same pair in a cell so large that nothing wraps. Exact to round-off: the contact
/// sees only r_ij and v'_i − v'_j + L r_ij.
#[test]
fn contact_across_a_corner_matches_the_unwrapped_pair_at_any_shear() {
    let law = frictional();
    let l = 6.0;
    let shear_rate = 0.3;
    let grad = Matrix3::new(0.0, shear_rate, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let branch = Vector3::new(0.55, 0.6, 0.5).normalize() * 0.99; // d = 1, overlap 0.01
    let v_rel = Vector3::new(0.02, -0.01, 0.03);
    let forces_after_steps = |cell: Cell, xi: Vector3<f64>| {
        let mut p = Particles::default();
        p.push(xi, 0.5, 1.0);
        p.push(xi - branch, 0.5, 1.0);
        p.v[0] = v_rel * 0.5;
        p.v[1] = -v_rel * 0.5;
        let options = Options {
            sort_particles: false,
            ..Options::default()
        };
        let mut sys = System::new(p, cell, law, options).unwrap();
        sys.velocity_gradient = grad;
        sys.run(20).unwrap();
        sys.snapshot()
            .contacts
            .iter()
            .map(|c| (c.force, c.branch))
            .collect::<Vec<_>>()
    };
    for strain in [0.0, 0.5, 3.0, 10.0] {
        let cell = sheared_cell(l, strain);
        // i just inside the corner at the origin: j's image lies across it.
        let corner = cell.to_cartesian(&Vector3::new(0.02, 0.03, 0.01));
        let wrapped = forces_after_steps(cell, corner);
        let big = Cell::orthogonal(100.0, 100.0, 100.0).unwrap();
        let free = forces_after_steps(big, Vector3::repeat(50.0));
        assert_eq!(
            wrapped.len(),
            1,
            "strain {strain}: the corner contact must be found"
        );
        assert_eq!(free.len(), 1);
        let (fw, bw) = wrapped[0];
        let (ff, bf) = free[0];
        assert!(
            (bw - bf).norm() < 1e-12,
            "strain {strain}: branch {bw:?} vs {bf:?}"
        );
        assert!(
            (fw - ff).norm() < 1e-9 * ff.norm(),
            "strain {strain}: force {fw:?} vs {ff:?}"
        );
    }
}

/// Spheres with zero fluctuation velocity and no contacts ride the affine field: after
/// shearing to γ = 10 (with basis reductions on the way), every position is the affine
/// image `F x0` of its start, up to a lattice vector of the current cell, with
/// F = I + γ e_x e_yᵀ; and v' stays exactly zero.
#[test]
fn zero_fluctuation_spheres_ride_the_affine_field() {
    let l = 10.0;
    let mut p = Particles::default();
    let mut starts = Vec::new();
    for a in 0..4 {
        for b in 0..4 {
            for c in 0..4 {
                let x = Vector3::new(a as f64 + 0.3, b as f64 + 0.6, c as f64 + 0.1) * (l / 4.0);
                p.push(x, 0.2, 1.0);
                starts.push(x);
            }
        }
    }
    let options = Options {
        sort_particles: false,
        time_step: TimeStepPolicy::default(),
        ..Options::default()
    };
    let mut sys = System::new(p, Cell::orthogonal(l, l, l).unwrap(), elastic(), options).unwrap();
    let rate = 1.0;
    sys.velocity_gradient = Matrix3::new(0.0, rate, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let steps = (10.0 / rate / sys.dt()).ceil() as u64;
    sys.run(steps).unwrap();
    let strain = rate * sys.time;
    assert!(strain >= 10.0);
    assert!(
        sys.counters.basis_reductions >= 9,
        "reductions {}",
        sys.counters.basis_reductions
    );
    let f = Matrix3::new(1.0, strain, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    for (k, x) in sys.particles.x.iter().enumerate() {
        let id = sys.particles.id[k] as usize;
        let n = sys.cell().to_reduced(&(x - f * starts[id]));
        let off = n.map(|c| (c - c.round()).abs()).max();
        assert!(
            off < 1e-9,
            "particle {id} left the affine field by {off:e} (reduced)"
        );
        assert_eq!(sys.particles.v[k], Vector3::zeros());
    }
}

/// Re-choosing the cell basis (H → H M, M unimodular) changes nothing physical: the
/// same packing set up with a skewed equivalent basis gives the same forces.
#[test]
fn basis_reduction_leaves_forces_unchanged() {
    let pack = pack_n1000();
    let forces = |cell: Cell| {
        let sys = System::new(
            pack.particles.clone(),
            cell,
            frictional(),
            Options::default(),
        )
        .unwrap();
        let mut f: Vec<(u64, Vector3<f64>)> = sys
            .particles
            .id
            .iter()
            .copied()
            .zip(sys.particles.force.iter().copied())
            .collect();
        f.sort_by_key(|e| e.0);
        (f, sys.counters.basis_reductions)
    };
    let (f0, r0) = forces(pack.cell.clone());
    let m = Matrix3::new(1.0, 3.0, -1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 1.0);
    let (f1, r1) = forces(Cell::new(pack.cell.matrix() * m).unwrap());
    assert_eq!(r0, 0);
    assert_eq!(r1, 1);
    let fmax = f0.iter().map(|e| e.1.norm()).fold(0.0, f64::max);
    for (a, b) in f0.iter().zip(&f1) {
        assert_eq!(a.0, b.0);
        assert!(
            (a.1 - b.1).norm() < 1e-9 * fmax,
            "particle {}: {:?} vs {:?}",
            a.0,
            a.1,
            b.1
        );
    }
}

/// One and two threads give bit-identical trajectories (fixed summation order), with
/// the forces summed in parallel (no size threshold) on two.
#[test]
fn one_and_two_threads_agree_bit_for_bit() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let pack = pack_n1000();
            let options = Options {
                parallel_min_pairs: 0,
                ..Options::default()
            };
            let mut sys = System::new(pack.particles, pack.cell, frictional(), options).unwrap();
            sys.velocity_gradient = Matrix3::new(0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            sys.run(3000).unwrap();
            (
                sys.particles.x.clone(),
                sys.particles.v.clone(),
                sys.particles.w.clone(),
            )
        })
    };
    let (x1, v1, w1) = run(1);
    let (x2, v2, w2) = run(2);
    assert!(
        x1 == x2 && v1 == v2 && w1 == w2,
        "trajectories differ between 1 and 2 threads"
    );
}

/// A shared-out step sums each particle's forces by segments of the pair list (its own
/// segment's pairs, then those of the others), a different order from the plain sum in
/// pair order of a step on one task: the two must agree to rounding. A sum of m terms
/// in two orders differs by at most 2 (m − 1) ε Σ|f| (Higham, *Accuracy and Stability
/// of Numerical Algorithms*, §4.2); asserted per particle with its contacts' m and Σ|f|.
#[test]
fn forces_summed_by_segments_are_the_plain_sums_to_rounding() {
    let build = |parallel_min_pairs| {
        let pack = pack_n1000();
        let options = Options {
            parallel_min_pairs,
            ..Options::default()
        };
        System::new(pack.particles, pack.cell, frictional(), options).unwrap()
    };
    // 4670 pairs: one segment by default, three shared out.
    let (plain, cut) = (build(usize::MAX), build(0));
    let snapshot = plain.snapshot();
    let n = plain.particles.len();
    let (mut terms, mut scale) = (vec![0usize; n], vec![0.0f64; n]);
    for c in &snapshot.contacts {
        for k in [c.i, c.j] {
            terms[k] += 1;
            scale[k] += c.force.norm();
        }
    }
    let mut reordered = 0;
    for k in 0..n {
        let (a, b) = (plain.particles.force[k], cut.particles.force[k]);
        let bound = 2.0 * terms[k].saturating_sub(1) as f64 * f64::EPSILON * scale[k];
        assert!(
            (a - b).amax() <= bound,
            "particle {k}: {a:?} against {b:?}, bound {bound:e}"
        );
        reordered += (a != b) as usize;
    }
    // Otherwise the segments were not in play.
    assert!(reordered > 0, "no particle's sum changed order");
    let net: Vector3<f64> = cut.particles.force.iter().sum();
    let total: f64 = scale.iter().sum();
    assert!(
        net.amax() <= 1e-13 * total,
        "net force {net:?} of Σ|f| {total:e}"
    );
}

/// Gross sliding: once sliding, the tangential force is μ_d f_n at every step (the
/// lecture's μ_sd rule). Elastic normal law, so no touching/parting correction enters.
#[test]
fn gross_sliding_force_is_dynamic_friction_times_normal_force_every_step() {
    let law = Composite::with_friction(
        LinearSpringDashpot {
            k: 1e7,
            gamma: 0.0,
            gamma_per_mass: 0.0,
        },
        CoulombSpring {
            k: 2.0 / 7.0 * 1e7,
            gamma: 0.0,
            gamma_per_mass: 0.0,
            mu_static: 0.02,
            mu_dynamic: 0.01,
        },
    );
    let mut p = Particles::default();
    let gap = 1e-4;
    p.push(Vector3::new(5.0 + 0.5 + gap, 5.0, 5.0), 0.5, 1.909859);
    p.push(Vector3::new(5.0 - 0.5 - gap, 5.0, 5.0), 0.5, 1.909859);
    p.v[0] = Vector3::new(-0.05, 0.01, 0.0);
    p.v[1] = Vector3::new(0.05, -0.01, 0.0);
    let options = Options {
        sort_particles: false,
        ..Options::default()
    };
    let mut sys =
        System::new(p, Cell::orthogonal(10.0, 10.0, 10.0).unwrap(), law, options).unwrap();
    let mut in_contact = 0;
    for _ in 0..2000 {
        sys.step().unwrap();
        for c in sys.snapshot().contacts {
            let n = c.branch.normalize();
            let f_n = c.force.dot(&n);
            let f_t = (c.force - n * f_n).norm();
            assert!(f_n > 0.0);
            assert!(
                (f_t - 0.01 * f_n).abs() <= 1e-12 * f_n,
                "f_t = {f_t:e}, μ_d f_n = {:e}",
                0.01 * f_n
            );
            in_contact += 1;
        }
    }
    assert!(
        in_contact > 40,
        "the collision must be resolved ({in_contact} steps)"
    );
}

/// A requested time step beyond t_c/50 is refused with the limit in the message.
#[test]
fn too_large_a_time_step_is_refused_with_the_limit() {
    let pack = pack_n1000();
    let options = Options {
        time_step: TimeStepPolicy {
            dt: Some(1e-3),
            ..TimeStepPolicy::default()
        },
        ..Options::default()
    };
    let err = System::new(pack.particles, pack.cell, elastic(), options)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("exceeds the limit") && err.contains("t_c"),
        "{err}"
    );
}

/// The tangential spring is loaded by the affine field. Two touching spheres too heavy
/// to move off it (ρ = 1e9) ride a velocity gradient for t = 0.1; the relative
/// velocity of the contact points is then `L (x_i − x_j)`, tangential in both cases
/// below, so the spring holds `k_t |L d| t` (μ = 100: no sliding). Checked for simple
/// shear (branch along z, L_xz = g: half stretch, half spin) and for a pure stretch
/// (branch at 45° in xz, L = diag(g, 0, −g)). Tolerance 1e-3: the branch turns by
/// g t = 1e-4 over the run, and the fluctuation motion is O(1e-9).
/// (YADE 2023.02a gives the stretch case to 1e-3 and half the force in simple shear:
/// VALIDATION.md, element tests.)
#[test]
fn tangential_spring_follows_the_affine_field() {
    let g = 1e-3;
    let s = 0.999 / 2f64.sqrt();
    let cases = [
        (
            Vector3::new(0.0, 0.0, 0.999),
            Matrix3::new(0.0, 0.0, g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        ),
        (
            Vector3::new(s, 0.0, s),
            Matrix3::new(g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -g),
        ),
    ];
    for (branch, l) in cases {
        let mut p = Particles::default();
        let centre = Vector3::new(5.0, 5.0, 5.0);
        p.push(centre, 0.5, 1e9);
        p.push(centre + branch, 0.5, 1e9);
        let law = Composite::with_friction(
            LinearSpringDashpot {
                k: 1e5,
                gamma: 0.0,
                gamma_per_mass: 0.0,
            },
            CoulombSpring {
                k: 1e5,
                gamma: 0.0,
                gamma_per_mass: 0.0,
                mu_static: 100.0,
                mu_dynamic: 100.0,
            },
        );
        let options = Options {
            time_step: TimeStepPolicy {
                dt: Some(1e-4),
                allow_large_dt: true,
                ..TimeStepPolicy::default()
            },
            ..Options::default()
        };
        let cell = Cell::orthogonal(10.0, 10.0, 10.0).unwrap();
        let mut sys = System::new(p, cell, law, options).unwrap();
        sys.velocity_gradient = l;
        for _ in 0..1000 {
            sys.step().unwrap();
        }
        let snap = sys.snapshot();
        let c = &snap.contacts[0];
        let n = c.branch.normalize();
        let ft = (c.force - n * n.dot(&c.force)).norm();
        let expected = 1e5 * (l * branch).norm() * sys.time;
        assert!(
            (ft - expected).abs() < 1e-3 * expected,
            "|f_t| = {ft}, expected k_t |L d| t = {expected}"
        );
    }
}

/// The same with the dearest law of the catalogue (hysteretic adhesive normal law with
/// a dashpot, damped Coulomb friction, rolling and torsion resistance): its history,
/// its touching and parting steps and its dissipation sums are thread-independent too.
#[test]
fn the_full_catalogue_law_is_thread_independent_bit_for_bit() {
    use grainlaw_rve::contact::normal::hysteretic::HystereticSpec;
    use grainlaw_rve::contact::torque::rolling::RollingSpringSpec;
    use grainlaw_rve::contact::torque::torsion::TorsionSpringSpec;
    use grainlaw_rve::contact::torque::ResistanceSpec;
    use grainlaw_rve::contact::{
        ContactSpec, CoulombSpec, MeanPair, NormalSpec, RollingSpec, TangentialSpec, TorsionSpec,
    };
    let resistance = ResistanceSpec {
        friction: 0.1,
        stiffness_ratio: 2.0 / 7.0,
        damping_ratio: 0.3,
    };
    let spec = ContactSpec {
        normal: NormalSpec::Hysteretic(HystereticSpec {
            loading_stiffness: 5e4,
            unloading_stiffness: 1e5,
            adhesion_stiffness: 1e4,
            damping_per_mass: Some(50.0),
            ..HystereticSpec::default()
        }),
        tangential: TangentialSpec::Coulomb(CoulombSpec {
            friction: 0.5,
            damping_ratio: 0.3,
            ..CoulombSpec::default()
        }),
        rolling: RollingSpec::Coulomb(RollingSpringSpec(resistance.clone())),
        torsion: TorsionSpec::Coulomb(TorsionSpringSpec(resistance)),
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let pack = pack_n1000();
            let options = Options {
                parallel_min_pairs: 0,
                ..Options::default()
            };
            let pair = MeanPair::of_spheres(0.5, 6.0 / std::f64::consts::PI);
            let law = spec.build(&pair).unwrap();
            let mut sys = law.system(pack.particles, pack.cell, options).unwrap();
            sys.set_velocity_gradient(Matrix3::new(0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0));
            sys.run(2000).unwrap();
            let p = sys.particles();
            (p.x.clone(), p.v.clone(), p.w.clone(), sys.dissipation())
        })
    };
    let one = run(1);
    let two = run(2);
    assert!(
        one == two,
        "trajectories or dissipation differ between 1 and 2 threads"
    );
}
