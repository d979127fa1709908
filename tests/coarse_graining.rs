//! Coarse graining: the simple cubic lattice in closed form, identities on a random
//! polydisperse packing, frame invariance, LAMMPS' own virial on LAMMPS' dumps, and the
//! rattler rule on engine and LAMMPS packings.

mod common;
use common::repo;

use grainlaw::driver::experiment::Experiment;
use grainlaw::scene::Scene;
use grainlaw_cg::fields::{Fields, Kernel, FIELD_NAMES};
use grainlaw_cg::invariants::six;
use grainlaw_cg::lammps::{self, DumpFormat};
use grainlaw_cg::rattlers::{
    corrected_coordination, MIN_CONTACTS_FRICTIONAL, MIN_CONTACTS_FRICTIONLESS,
};
use grainlaw_cg::tensors::sphere_volume;
use grainlaw_cg::{Contact, RattlerRule, Snapshot, Tensors};
use grainlaw_rve::contact::MeanPair;
use grainlaw_rve::packing::Packing;
use grainlaw_rve::Options;
use nalgebra::{Matrix3, Rotation3, Vector3};

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// n³ spheres of radius a on a simple cubic lattice of spacing L = 2a − δ, each pair
/// of neighbours pressed with the linear force k δ along the lattice axis.
fn simple_cubic(n: usize, a: f64, delta: f64, k: f64) -> Snapshot {
    let l = 2.0 * a - delta;
    let idx = |i: usize, j: usize, m: usize| (i * n + j) * n + m;
    let mut s = Snapshot {
        cell: Matrix3::identity() * (l * n as f64),
        ..Default::default()
    };
    for i in 0..n {
        for j in 0..n {
            for m in 0..n {
                s.positions
                    .push(Vector3::new(i as f64, j as f64, m as f64) * l);
                s.velocities.push(Vector3::zeros());
                s.angular_velocities.push(Vector3::zeros());
                s.radii.push(a);
                s.masses.push(1.0);
                s.ids.push(idx(i, j, m) as u64);
                // Contacts towards +x, +y, +z (periodic), each counted once.
                for axis in 0..3 {
                    let mut t = [i, j, m];
                    t[axis] = (t[axis] + 1) % n;
                    let mut branch = Vector3::zeros();
                    branch[axis] = -l; // from the +axis neighbour j to i
                    s.contacts.push(Contact {
                        i: idx(i, j, m),
                        j: idx(t[0], t[1], t[2]),
                        branch,
                        force: branch / l * (k * delta),
                    });
                }
            }
        }
    }
    s
}

/// Closed forms of the cubic lattice: a = 0.5, δ = 0.01, k = 1e5 → p = kδ/L² = 1020.30, φ = 0.539626,
/// F_xx = 2φ, tr F = 6φ (each sphere has 6 contacts, two per axis). The closed forms
/// hold to round-off, so the tolerance is 1e-9 relative; the quoted 6-digit values are
/// checked to their last digit.
#[test]
fn simple_cubic_lattice_matches_the_closed_forms() {
    let s = simple_cubic(4, 0.5, 0.01, 1e5);
    let t = Tensors::of(&s);
    let l: f64 = 0.99;
    let p = 1e5 * 0.01 / (l * l);
    let phi = sphere_volume(0.5) / l.powi(3);
    assert!(rel(t.p, p) < 1e-9, "p = {} vs {p}", t.p);
    assert!((t.p - 1020.30).abs() < 0.005, "p = {}", t.p);
    assert!(rel(t.volume_fraction, phi) < 1e-9);
    assert!((t.volume_fraction - 0.539626).abs() < 5e-7);
    assert!(rel(t.fabric[(0, 0)], 2.0 * phi) < 1e-9);
    assert!(rel(t.fabric.trace(), 6.0 * phi) < 1e-9);
    assert!(t.q.abs() < 1e-9 * p, "an isotropic lattice has q = 0");
    assert_eq!(t.coordination, 6.0);
    assert_eq!(t.coordination_corrected, 6.0);
    assert_eq!(t.rattlers, 0);
    // Isotropic normals: every Ouadfel–Rothenburg anisotropy vanishes.
    let a = &t.anisotropies;
    for m in [a.contact, a.branch, a.normal_force, a.tangential_force] {
        assert!(m.norm() < 1e-12, "{m}");
    }
}

/// Normal-force anisotropy on the lattice with f_x = 2 f_y = 2 f_z: with isotropic
/// normals N = diag(2, 1, 1) f/3, tr N = 4f/3, a^n = 15/(2 tr N)(N − tr N I/3)
/// = diag(5/4, −5/8, −5/8) (derived by hand; exact to round-off).
#[test]
fn normal_force_anisotropy_of_an_anisotropic_lattice() {
    let mut s = simple_cubic(3, 0.5, 0.01, 1e5);
    for c in &mut s.contacts {
        if c.branch.x != 0.0 {
            c.force *= 2.0;
        }
    }
    let a = Tensors::of(&s).anisotropies.normal_force;
    let want = Matrix3::from_diagonal(&Vector3::new(1.25, -0.625, -0.625));
    assert!((a - want).norm() < 1e-12, "{a}");
}

/// Rattlers are removed iteratively: a chain hanging on a rigid core loses every
/// link, because removing the end lowers its neighbour below four contacts (the
/// frictionless rule; both rules on a richer graph: `grainlaw_cg::rattlers` tests).
#[test]
fn rattlers_are_removed_iteratively() {
    // A complete graph K6 (5 contacts each) and a chain 6–7–8 attached to node 0.
    let mut s = Snapshot::default();
    for _ in 0..9 {
        s.positions.push(Vector3::zeros());
        s.radii.push(0.5);
        s.masses.push(1.0);
    }
    let mut link = |i: usize, j: usize| {
        s.contacts.push(Contact {
            i,
            j,
            branch: Vector3::x(),
            force: Vector3::x(),
        })
    };
    for i in 0..6 {
        for j in i + 1..6 {
            link(i, j);
        }
    }
    link(0, 6);
    link(6, 7);
    link(7, 8);
    let (z, rattlers) = corrected_coordination(&s, MIN_CONTACTS_FRICTIONLESS);
    assert_eq!(rattlers, 3);
    assert_eq!(z, 5.0);
}

/// A sheared, frictional, polydisperse packing (the benchmark's LAMMPS packing, with
/// velocities) as the engine emits it.
fn sheared_packing_snapshot() -> Snapshot {
    let pack = Packing::read_lammps_data(&repo("data/packings/pack_N1000.data.gz"))
        .expect("the packing reads");
    let pair = MeanPair::of_spheres(0.5, 6.0 / std::f64::consts::PI);
    let law = grainlaw::cli::bench::lammps_contact().build(&pair).unwrap();
    let mut sys = law
        .system(pack.particles, pack.cell, Options::default())
        .unwrap();
    sys.set_velocity_gradient(Matrix3::new(0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0));
    sys.run(300).unwrap();
    let s = sys.snapshot();
    assert!(s.contacts.len() > 2000, "a dense packing");
    s
}

/// Identities (definitions in DESIGN.md): tr F = Σ_p V_p C_p / V exactly (C_p the
/// contacts of p), and the integral over the cell of every coarse-grained field equals
/// the cell total. The grid is conservative by construction (each source's weights
/// are normalised over the grid), so 1e-10 is round-off over ~1e5 sources; what can
/// fail is the bookkeeping: periodic images, branch-line segments, the plane split.
#[test]
fn fabric_trace_and_field_integrals_equal_the_cell_totals() {
    let s = sheared_packing_snapshot();
    let t = Tensors::of(&s);
    let mut count = vec![0usize; s.positions.len()];
    for c in &s.contacts {
        count[c.i] += 1;
        count[c.j] += 1;
    }
    let weighted: f64 = (0..count.len())
        .map(|p| sphere_volume(s.radii[p]) * count[p] as f64)
        .sum::<f64>()
        / s.volume();
    assert!(rel(t.fabric.trace(), weighted) < 1e-12);
    assert!(
        t.stress_antisymmetric > 0.0,
        "friction makes l ⊗ f asymmetric"
    );

    let v = s.volume();
    let mass: f64 = s.masses.iter().sum();
    let momentum: Vector3<f64> = s
        .velocities
        .iter()
        .zip(&s.masses)
        .map(|(v, m)| v * *m)
        .sum();
    let totals: Vec<(String, f64)> = {
        let mut out: Vec<(String, f64)> = [
            ("density", mass),
            ("volume_fraction", t.volume_fraction * v),
            ("momentum_x", momentum.x),
            ("momentum_y", momentum.y),
            ("momentum_z", momentum.z),
        ]
        .map(|(n, x)| (n.to_string(), x))
        .into();
        let groups = [
            ("stress_kinetic", six(&t.stress_kinetic)),
            ("stress_contact", six(&t.stress_contact)),
            ("fabric", six(&t.fabric)),
        ];
        for (prefix, c) in groups {
            for (a, comp) in ["xx", "yy", "zz", "yz", "xz", "xy"].iter().enumerate() {
                out.push((format!("{prefix}_{comp}"), c[a] * v));
            }
        }
        out
    };
    assert_eq!(totals.len(), FIELD_NAMES.len());
    let scale_of = |name: &str| match name {
        n if n.starts_with("stress") => t.p * v,
        n if n.starts_with("fabric") => t.fabric.trace() * v,
        n if n.starts_with("momentum") => s
            .velocities
            .iter()
            .zip(&s.masses)
            .map(|(v, m)| v.norm() * m)
            .sum(),
        _ => mass.max(t.volume_fraction * v),
    };
    let mean_d = 2.0 * s.radii.iter().sum::<f64>() / s.radii.len() as f64;
    for kernel in [
        Kernel::Gauss {
            width: 0.5 * mean_d,
        },
        Kernel::Gauss {
            width: 2.0 * mean_d,
        },
        Kernel::Lucy {
            width: 1.5 * mean_d,
        },
        Kernel::Lucy {
            width: 6.0 * mean_d,
        },
    ] {
        let f = Fields::of(&s, kernel, [10, 9, 8]).unwrap();
        for (name, total) in &totals {
            let got = f.integral(name);
            let err = (got - total).abs() / scale_of(name);
            assert!(err < 1e-10, "{kernel:?} {name}: {got} vs {total} ({err:e})");
        }
        assert!(f.homogeneity().is_finite() && f.homogeneity() > 0.0);
    }
}

/// The kernels are normalised: ∫ 4π r² φ(r) dr = 1 (Simpson, 2000 intervals, error
/// ~1e-12 for these smooth integrands), and the raw grid sum approaches 1 as the grid is
/// refined (the sampling error is what normalisation removes).
#[test]
fn kernels_integrate_to_one() {
    for k in [Kernel::Gauss { width: 0.7 }, Kernel::Lucy { width: 1.3 }] {
        let c = k.support();
        let n = 2000;
        let h = c / n as f64;
        // The integrand's value at r = c is its limit from inside.
        let g = |r: f64| 4.0 * std::f64::consts::PI * r * r * k.value(r.min(c * (1.0 - 1e-15)));
        let mut sum = g(0.0) + g(c);
        for i in 1..n {
            sum += g(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        let integral = sum * h / 3.0;
        assert!((integral - 1.0).abs() < 1e-9, "{k:?}: {integral}");
    }
    let s = simple_cubic(2, 0.5, 0.01, 1e5);
    let coarse = Fields::of(&s, Kernel::Gauss { width: 0.4 }, [8, 8, 8]).unwrap();
    let fine = Fields::of(&s, Kernel::Gauss { width: 0.4 }, [32, 32, 32]).unwrap();
    // Measured: 1.3e-4 at spacing 0.15 w; the jump at the 3w cut limits the rate.
    let (c, f) = (coarse.kernel_sampling_error, fine.kernel_sampling_error);
    assert!(f < 1e-3 && f < c / 4.0, "coarse {c:e}, fine {f:e}");
}

/// Frame invariance: translating the snapshot changes nothing; rotating it by Q turns
/// every tensor T into Q T Qᵀ and leaves the scalars alone (1e-12 relative: round-off).
#[test]
fn tensors_transform_as_tensors_under_rigid_motions() {
    let s = sheared_packing_snapshot();
    let t = Tensors::of(&s);
    let q = Rotation3::from_euler_angles(0.3, -1.1, 2.0).into_inner();
    let mut moved = s.clone();
    let shift = Vector3::new(3.3, -7.1, 0.4);
    moved.cell = q * s.cell;
    for x in &mut moved.positions {
        *x = q * (*x + shift);
    }
    for v in &mut moved.velocities {
        *v = q * *v;
    }
    for c in &mut moved.contacts {
        c.branch = q * c.branch;
        c.force = q * c.force;
    }
    let u = Tensors::of(&moved);
    let close = |a: Matrix3<f64>, b: Matrix3<f64>, what: &str| {
        let r = q * b * q.transpose();
        assert!(
            (a - r).norm() < 1e-12 * b.norm().max(1e-300),
            "{what}: {a} vs {r}"
        );
    };
    close(u.stress, t.stress, "stress");
    close(u.stress_contact, t.stress_contact, "stress_contact");
    close(u.stress_kinetic, t.stress_kinetic, "stress_kinetic");
    close(u.fabric, t.fabric, "fabric");
    close(
        u.anisotropies.branch,
        t.anisotropies.branch,
        "branch anisotropy",
    );
    close(
        u.anisotropies.tangential_force,
        t.anisotropies.tangential_force,
        "tangential force anisotropy",
    );
    for (a, b) in [
        (u.p, t.p),
        (u.q, t.q),
        (u.lode_angle, t.lode_angle),
        (u.anisotropy, t.anisotropy),
        (u.volume_fraction, t.volume_fraction),
    ] {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} vs {b}");
    }
    assert_eq!(u.coordination_corrected, t.coordination_corrected);
}

struct LammpsRun {
    snapshots: Vec<Snapshot>,
    /// LAMMPS' `compute pressure NULL virial`: step, [pxx pyy pzz pxy pxz pyz].
    pressure: Vec<(u64, [f64; 6])>,
}

fn lammps_run(tag: &str) -> LammpsRun {
    let dir = repo("data/lammps/cg");
    let atoms = lammps::read_atoms(&dir.join(format!("atoms_{tag}.dump.gz"))).unwrap();
    let pairs_path = dir.join(format!("pairs_{tag}.dump.gz"));
    let pairs = lammps::read_pairs(&pairs_path, &DumpFormat::Lammps.default_roles()).unwrap();
    let snapshots = lammps::snapshots(&atoms, &pairs, &pairs_path, &Matrix3::zeros()).unwrap();
    let text = std::fs::read_to_string(dir.join(format!("pressure_{tag}.txt"))).unwrap();
    let pressure = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            (v[0] as u64, std::array::from_fn(|a| v[2 + a]))
        })
        .collect();
    LammpsRun {
        snapshots,
        pressure,
    }
}

/// Largest |σ_contact + P_virial| component over p, per dumped step. LAMMPS' pressure
/// is compression positive: P = (1/V) Σ del ⊗ f, with del = x_i − x_j and f on i, so
/// the contact Cauchy stress is −P.
fn virial_mismatch(run: &LammpsRun) -> Vec<(u64, f64)> {
    assert_eq!(run.snapshots.len(), run.pressure.len());
    run.snapshots
        .iter()
        .zip(&run.pressure)
        .map(|(s, (step, p))| {
            assert_eq!(s.timestep, *step);
            let t = Tensors::of(s);
            let c = t.stress_contact;
            let ours = [
                c[(0, 0)],
                c[(1, 1)],
                c[(2, 2)],
                c[(0, 1)],
                c[(0, 2)],
                c[(1, 2)],
            ];
            let mean = (p[0] + p[1] + p[2]) / 3.0;
            let worst = (0..6).map(|a| (ours[a] + p[a]).abs()).fold(0.0, f64::max);
            (*step, worst / mean)
        })
        .collect()
}

/// data/lammps/cg: N = 2000 triclinic, gran/hooke/history, fix deform xy erate 0.1
/// remap v, dumped at steps 0, 500, 1000 (VALIDATION.md, "Coarse graining vs LAMMPS").
///
/// At step 0 the forces of pair/local and of the virial come from the same positions
/// and velocities: 1e-9 (we measure 2e-16). At later steps pair/local re-evaluates the
/// pair with end-of-step velocities while the virial used the half-step ones; the
/// issue bounds that at 1e-3 of p (we measure 2.0e-4 frictionless, 3.6e-4 frictional).
#[test]
fn contact_stress_equals_lammps_virial() {
    let frictionless = virial_mismatch(&lammps_run("frictionless"));
    assert!(frictionless[0].1 < 1e-9, "{frictionless:?}");
    for &(step, e) in &frictionless[1..] {
        assert!(e < 1e-3, "frictionless step {step}: {e:e}");
    }
    let frictional = virial_mismatch(&lammps_run("frictional"));
    for &(step, e) in &frictional[1..] {
        assert!(e < 1e-3, "frictional step {step}: {e:e}");
    }
}

/// The check of that explanation, with the dashpots off (γ_n = γ_t = 0, μ = 0.5): the
/// velocity dependence is gone, and the mismatch drops from 2e-4 (frictionless, with
/// dashpots) to 1.1e-5 and 3.6e-5 of p at steps 500 and 1000 — the remainder is the
/// tangential history spring, which pair/local re-evaluates from the stored history
/// rather than taking the force pair compute applied. Both runs match to round-off at
/// step 0. LAMMPS' pxy is Σ del_x f_y, the *unsymmetrised* contact sum: with friction it
/// differs from the symmetric part by the antisymmetric part (3 % of p at step 0 of the
/// frictional run here), so the comparison is made component by component on l ⊗ f.
/// The bound 1e-4 is the measurement with margin (VALIDATION.md).
#[test]
fn without_dashpots_lammps_pair_local_matches_its_virial_closely() {
    let undamped = virial_mismatch(&lammps_run("undamped"));
    assert!(undamped[0].1 < 1e-9, "{undamped:?}");
    for &(step, e) in &undamped[1..] {
        assert!(e < 1e-4, "undamped step {step}: {e:e}");
    }
    let frictional = virial_mismatch(&lammps_run("frictional"));
    assert!(frictional[0].1 < 1e-9, "{frictional:?}");
}

/// The reader refuses a pair dump whose columns do not match the roles, naming the
/// file and line, and a pair naming an atom that is not in the atoms dump.
#[test]
fn dump_errors_name_the_file_and_line() {
    let dir = std::env::temp_dir().join(format!("grainlaw_cg_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pairs = dir.join("pairs.dump");
    std::fs::write(
        &pairs,
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
         ITEM: ENTRIES c_1[1] c_1[2] c_2[1]\n1 2 0.5\n",
    )
    .unwrap();
    let err = lammps::read_pairs(&pairs, &DumpFormat::Lammps.default_roles()).unwrap_err();
    assert_eq!(err.line, 9);
    assert!(err.to_string().contains("3 columns"), "{err}");
    let atoms = dir.join("atoms.dump");
    std::fs::write(
        &atoms,
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
         ITEM: ATOMS id x y z radius vx vy vz\n1 0 0 0 0.5 0 0 0\n",
    )
    .unwrap();
    let err = lammps::read_atoms(&atoms).unwrap_err();
    assert_eq!(err.line, 9);
    assert!(err.to_string().contains("`mass`"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The coordination of the load-bearing particles counted in one pass: the particles
/// with at least 2 force-carrying contacts (compressive normal force, f·l > 0) and the
/// force-carrying contacts between them, `2 N_c / N` over those. This is the reference
/// for the frictional rule: the peel differs from it only by its later passes (a
/// particle left with one contact when its partner goes) and by the contacts it counts
/// although their normal force is not compressive (a dashpot pulling apart).
fn load_bearing_coordination(s: &Snapshot) -> f64 {
    let carrying: Vec<&Contact> = s
        .contacts
        .iter()
        .filter(|c| c.force.dot(&c.branch) > 0.0)
        .collect();
    let mut count = vec![0usize; s.positions.len()];
    for c in &carrying {
        count[c.i] += 1;
        count[c.j] += 1;
    }
    let kept = count.iter().filter(|&&k| k >= 2).count();
    let contacts = carrying
        .iter()
        .filter(|c| count[c.i] >= 2 && count[c.j] >= 2)
        .count();
    2.0 * contacts as f64 / kept as f64
}

/// 300 spheres of the default scene (Coulomb μ = 0.5 in the tests) prepared to p = 100
/// (p d/k = 1e-3) with `friction` during the preparation; its snapshot and the
/// prepared row's tensors (what `series.csv` reports for stage 0).
fn prepared(friction: f64) -> (Snapshot, Tensors) {
    let mut scene = Scene::default();
    scene.particles.count = 300;
    scene.preparation.friction = friction;
    let mut e = Experiment::new(&scene, Arc::new(AtomicBool::new(false))).expect("it builds");
    e.prepare(&mut |_, _, _| {}).expect("the preparation runs");
    assert!(e.stages[0].is_equilibrium(), "{}", e.stages[0].end);
    (e.sys.snapshot(), e.rows[0].tensors.clone())
}

/// A loose frictional packing (prepared with μ = 0.5: φ ≈ 0.576, C = 4.17; the issue's
/// case) and the dense one of the same scene prepared frictionless.
///
/// Frictional: the forces show friction, so the rule is 2 (Thornton 2000) and C* is the
/// load-bearing coordination within 2 %. In static equilibrium (kinetic/elastic below
/// 1e-4) a particle cannot hold on one contact and, without cohesion, no contact pulls,
/// so the two counts are equal (measured: equal, C* = 4.620, the 29 rattlers are the
/// particles without contact); 2 % is what one particle still moving would shift them
/// (C*/N* ≈ 4.6/270 = 1.7 %). C* must lie between the frictional and the frictionless
/// isostatic counts, 4 and 6 (6N degrees of freedom against 3 constraints per sticking
/// contact, 3N against 1; jammed frictional packings fall from 6 towards 4 as μ grows,
/// Song, Wang & Makse 2008, Silbert 2010), up to the 6/N* of the rigid motions. The frictionless rule would leave nothing (measured: all 300
/// rattle), which is what `coordination_corrected` reported before.
///
/// Frictionless preparation: tangential forces are round-off (measured 8e-14), the rule
/// is 4, and C* ≥ 6 − 6/N*, the isostatic bound of a jammed frictionless packing
/// (measured 6.32).
#[test]
fn rattler_rule_follows_the_friction_of_engine_packings() {
    let (s, row) = prepared(0.5);
    let t = Tensors::of(&s);
    assert_eq!(
        row.coordination_corrected, t.coordination_corrected,
        "the series' value"
    );
    assert_eq!(t.rattler_min_contacts, MIN_CONTACTS_FRICTIONAL);
    let kept = (s.positions.len() - t.rattlers) as f64;
    let reference = load_bearing_coordination(&s);
    assert!(
        rel(t.coordination_corrected, reference) < 0.02,
        "C* = {} vs {reference} (C = {}, φ = {})",
        t.coordination_corrected,
        t.coordination,
        t.volume_fraction
    );
    assert!(
        t.coordination_corrected >= 4.0 - 6.0 / kept && t.coordination_corrected < 6.0,
        "C* = {}",
        t.coordination_corrected
    );
    assert!(t.rattler_fraction < 0.5, "{}", t.rattler_fraction);
    let four = Tensors::with_rattler_rule(&s, RattlerRule::MinContacts(4));
    assert!(four.rattler_fraction > 0.9, "{}", four.rattler_fraction);

    let (s, _) = prepared(0.0);
    let t = Tensors::of(&s);
    assert_eq!(t.rattler_min_contacts, MIN_CONTACTS_FRICTIONLESS);
    let kept = (s.positions.len() - t.rattlers) as f64;
    assert!(
        t.coordination_corrected >= 6.0 - 6.0 / kept,
        "C* = {}",
        t.coordination_corrected
    );
}

/// The LAMMPS cross-check runs (data/lammps/cg: N = 2000, sheared at erate 0.1).
///
/// Frictional and undamped frictional, steps 500 and 1000: the rule read from the forces
/// is 2, and C* is the load-bearing coordination within 0.5 % (measured 0.12–0.23 %:
/// the peel's later passes take 6 of 2000 particles more in the undamped run at step
/// 500, and it keeps the ≤ 12 contacts whose dashpot pulls; each such particle or
/// contact moves C* by about 1/N*). The frictionless rule would leave nothing: C ≈ 4.4–4.5.
///
/// Frictional at step 0 is not compared: the dashpots of the initial velocity ramp pull
/// on 62 contacts, which the peel keeps (0.9 % apart).
///
/// Undamped at step 0: no tangential spring has been loaded and there is no tangential
/// dashpot, so the forces cannot show the friction and the rule read is 4 (the
/// documented limit of reading it from the forces); told 2 it agrees the same way.
///
/// Frictionless (μ = 0): the rule read is 4 at every step, also where LAMMPS' sheared
/// boundary pairs leave their branch by 3e-4 of the mean normal force (below the 1e-2
/// tolerance); C* = 0 there is the 4-core of C = 4.75 being empty: frictionless spheres
/// at C < 6 are not a rigid network.
#[test]
fn rattler_rule_on_the_lammps_cross_check_dumps() {
    for tag in ["frictional", "undamped"] {
        for s in &lammps_run(tag).snapshots {
            let t = Tensors::of(s);
            let reference = load_bearing_coordination(s);
            let frictional = Tensors::with_rattler_rule(s, RattlerRule::MinContacts(2));
            if s.timestep == 0 && tag == "undamped" {
                assert_eq!(t.rattler_min_contacts, MIN_CONTACTS_FRICTIONLESS);
            } else {
                assert_eq!(
                    t.rattler_min_contacts, MIN_CONTACTS_FRICTIONAL,
                    "{tag} {}",
                    s.timestep
                );
                assert_eq!(t.coordination_corrected, frictional.coordination_corrected);
            }
            if s.timestep > 0 || tag == "undamped" {
                let c = frictional.coordination_corrected;
                assert!(
                    rel(c, reference) < 5e-3,
                    "{tag} step {}: C* = {c} vs {reference}",
                    s.timestep
                );
            }
            let four = Tensors::with_rattler_rule(s, RattlerRule::MinContacts(4));
            assert!(
                four.rattler_fraction > 0.9,
                "{tag}: {}",
                four.rattler_fraction
            );
        }
    }
    for s in &lammps_run("frictionless").snapshots {
        assert_eq!(
            Tensors::of(s).rattler_min_contacts,
            MIN_CONTACTS_FRICTIONLESS
        );
    }
}
