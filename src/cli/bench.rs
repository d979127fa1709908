//! `grainlaw bench`: the dense, frictional, polydisperse periodic shear scene of
//! `data/lammps/periodic_shear.in` (LAMMPS gran/hooke/history: kn = 1e5, kt = 2/7 kn,
//! γn = 200, γt = 100 per unit reduced mass, μ = 0.5, dt = 1.0302e-4, φ = 0.64,
//! simple shear at 0.1), run by grainlaw and, with `--lammps`, by LAMMPS in the same
//! session from the same packing. Prints particle-steps per second per core for both
//! and their ratio.

use grainlaw_rve::contact::{
    ContactSpec, CoulombSpec, LinearSpec, MeanPair, NormalSpec, TangentialSpec,
};
use grainlaw_rve::packing::Packing;
use grainlaw_rve::{Options, Rve, TimeStepPolicy};
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Debug, clap::Args)]
pub struct BenchArgs {
    /// Sizes to run: 1000 and 8000 are the prepared packings, larger cubes of 1000
    /// (27000 = 3³ × 1000) are periodic tilings of the N = 1000 packing.
    #[arg(long, value_delimiter = ',', default_value = "1000,8000,27000")]
    pub sizes: Vec<usize>,
    /// Particle-steps per size (steps = this / N, at least 200).
    #[arg(long, default_value_t = 2.0e7)]
    pub work: f64,
    /// Steps per size instead of --work: every size is sheared to the same strain, so
    /// that the sizes' costs compare one state. With --work a small system runs
    /// further and gathers contacts (N = 1000: Z = 2.26 after 200 steps, 2.60 after
    /// 10 000), which makes each of its particle-steps dearer.
    #[arg(long, conflicts_with = "work")]
    pub steps: Option<u64>,
    /// Threads for grainlaw (the figure is reported per core).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Also run LAMMPS (`lmp` on the PATH) on the same scene and packing.
    #[arg(long)]
    pub lammps: bool,
    /// Folder with pack_N1000.data.gz and pack_N8000.data.gz.
    #[arg(long, default_value = "data/packings")]
    pub packings: PathBuf,
    /// Benchmark what the contact law costs instead: the frictionless linear kernel
    /// against the full one (hysteretic adhesive + Coulomb friction + rolling + torsion),
    /// alternating, on the same packing, dt and shear, at each size.
    #[arg(long)]
    pub kernels: bool,
    /// Benchmark coarse graining instead: the tensors of a ~1e5-contact snapshot and the
    /// fields of a 1.2e4-particle snapshot on a 32³ grid, with 1 and with --threads
    /// threads (the 1-thread run is the baseline of the ratio).
    #[arg(long)]
    pub cg: bool,
    /// Benchmark the threads instead: the scene on 1 thread and on --threads threads,
    /// in alternating bursts in the same process (ten each, a tenth of the work or the
    /// steps a burst), so that both see the same load of a shared machine; prints the
    /// rates and the median of the bursts' ratios, and fails if the two runs' states
    /// differ in any bit at the end.
    #[arg(long)]
    pub scaling: bool,
}

impl BenchArgs {
    /// The steps of each of `parts` runs of `n` particles (at least `least`).
    fn steps_of(&self, n: usize, parts: usize, least: u64) -> u64 {
        let total = self.steps.map_or(self.work / n as f64, |s| s as f64);
        ((total / parts as f64) as u64).max(least)
    }
}

/// The benchmark's contact law (LAMMPS `gran/hooke/history 1e5 NULL 200 NULL 0.5 1`:
/// k_n = 1e5, k_t = 2/7 k_n, γ_n = 200 per unit reduced mass, γ_t = γ_n/2, μ = 0.5), in
/// the scene's terms.
pub fn lammps_contact() -> ContactSpec {
    ContactSpec {
        normal: NormalSpec::Linear(LinearSpec {
            stiffness: Some(1e5),
            damping_per_mass: Some(200.0),
            ..LinearSpec::default()
        }),
        tangential: TangentialSpec::Coulomb(CoulombSpec {
            friction: 0.5,
            dynamic_friction: None,
            stiffness_ratio: 2.0 / 7.0,
            damping_ratio: 0.5,
        }),
        ..ContactSpec::default()
    }
}

/// LAMMPS' dt = t_c/50 for the mean pair, t_c/36 for the lightest: above grainlaw's
/// default, so the benchmark overrides explicitly.
pub const LAMMPS_DT: f64 = 1.0302e-4;
pub const SHEAR_RATE: f64 = 0.1;

pub fn packing(dir: &Path, n: usize) -> Result<Packing, String> {
    let direct = dir.join(format!("pack_N{n}.data.gz"));
    if direct.exists() {
        return Packing::read_lammps_data(&direct);
    }
    let base = Packing::read_lammps_data(&dir.join("pack_N1000.data.gz"))?;
    let k = ((n / 1000) as f64).cbrt().round() as usize;
    if k * k * k * 1000 != n {
        return Err(format!(
            "size {n}: only 1000, 8000 and 1000·k³ (tilings) are available"
        ));
    }
    Ok(base.tiled(k, k, k))
}

/// The benchmark scene as a system: the LAMMPS law and dt, sheared at `SHEAR_RATE`.
/// LAMMPS adds the streaming profile with `velocity ramp` and keeps it with `remap v`;
/// here it is the affine field L x, implicit in the fluctuation velocities.
fn sheared_system(pack: Packing, contact: &ContactSpec) -> Result<Box<dyn Rve>, String> {
    let options = Options {
        time_step: TimeStepPolicy {
            dt: Some(LAMMPS_DT),
            allow_large_dt: true,
            ..TimeStepPolicy::default()
        },
        // The bare engine: nothing reads the stress between steps.
        virial: false,
        ..Options::default()
    };
    // No part of this law depends on the mean pair (the dashpots are per unit mass).
    let pair = MeanPair::of_spheres(0.5, 6.0 / std::f64::consts::PI);
    let law = contact.build(&pair).map_err(|e| e.to_string())?;
    let mut sys = law
        .system(pack.particles, pack.cell, options)
        .map_err(|e| e.to_string())?;
    sys.set_velocity_gradient(Matrix3::new(
        0.0, SHEAR_RATE, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ));
    Ok(sys)
}

/// Particle-steps per second of grainlaw on the scene.
pub fn run_grainlaw(pack: &Packing, steps: u64) -> Result<(f64, f64), String> {
    run_law(pack, &lammps_contact(), steps)
}

/// Particle-steps per second and coordination of the scene with the law `contact`.
fn run_law(pack: &Packing, contact: &ContactSpec, steps: u64) -> Result<(f64, f64), String> {
    let mut sys = warmed_system(pack, contact)?;
    let t0 = Instant::now();
    sys.run(steps).map_err(|e| e.to_string())?;
    let secs = t0.elapsed().as_secs_f64();
    let n = pack.particles.len() as f64;
    Ok((n * steps as f64 / secs, sys.contact_count() as f64 / n))
}

/// The scene after a few untimed steps, as LAMMPS' `run 0` set-up is untimed too.
fn warmed_system(pack: &Packing, contact: &ContactSpec) -> Result<Box<dyn Rve>, String> {
    let mut sys = sheared_system(pack.clone(), contact)?;
    sys.run(20).map_err(|e| e.to_string())?;
    Ok(sys)
}

/// The thread pool of a benchmark with `threads` threads.
fn pool(threads: usize) -> Result<rayon::ThreadPool, String> {
    crate::studies::plan::pool(threads.max(1)).map_err(|e| e.to_string())
}

/// Particle-steps per second of LAMMPS (serial), from its `Loop time` line.
pub fn run_lammps(pack: &Packing, n: usize, steps: u64) -> Result<f64, String> {
    let dir = std::env::temp_dir().join(format!("grainlaw-bench-{}-{n}", std::process::id()));
    for sub in ["data", "csv", "logs"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(|e| e.to_string())?;
    }
    std::fs::write(
        dir.join(format!("data/bench_N{n}.data")),
        pack.to_lammps_data(),
    )
    .map_err(|e| e.to_string())?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/lammps/periodic_shear.in");
    let out = std::process::Command::new("lmp")
        .current_dir(&dir)
        .args([
            "-in",
            &script.to_string_lossy(),
            "-var",
            "N",
            &n.to_string(),
        ])
        .args([
            "-var",
            "pack",
            &format!("bench_N{n}"),
            "-var",
            "tag",
            "bench",
        ])
        .args([
            "-var",
            "nshear",
            &steps.to_string(),
            "-log",
            "logs/bench.log",
            "-screen",
            "none",
        ])
        .output()
        .map_err(|e| format!("could not start lmp (apt-get install lammps): {e}"))?;
    let log = std::fs::read_to_string(dir.join("logs/bench.log")).unwrap_or_default();
    let _ = std::fs::remove_dir_all(&dir);
    if !out.status.success() {
        return Err(format!(
            "lmp failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    // "Loop time of 3.2 on 1 procs for 20000 steps with 1000 atoms" — the last one is
    // the timed shear stage.
    let line = log
        .lines()
        .rfind(|l| l.starts_with("Loop time of"))
        .ok_or("no 'Loop time' line in the LAMMPS log")?;
    let w: Vec<&str> = line.split_whitespace().collect();
    let secs: f64 = w[3].parse().map_err(|_| format!("unreadable: {line}"))?;
    let nsteps: f64 = w[8].parse().map_err(|_| format!("unreadable: {line}"))?;
    let atoms: f64 = w[11].parse().map_err(|_| format!("unreadable: {line}"))?;
    Ok(atoms * nsteps / secs)
}

/// A snapshot of the benchmark scene tiled `k` times, after a few sheared steps.
fn cg_snapshot(args: &BenchArgs, tiles: [usize; 3]) -> Result<grainlaw_cg::Snapshot, String> {
    let pack = packing(&args.packings, 1000)?.tiled(tiles[0], tiles[1], tiles[2]);
    let mut sys = sheared_system(pack, &lammps_contact())?;
    sys.run(10).map_err(|e| e.to_string())?;
    Ok(sys.snapshot())
}

/// Median wall time of `reps` calls of `f`, in seconds.
fn median_time(reps: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..reps)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn run_cg(args: &BenchArgs) -> Result<(), String> {
    use grainlaw_cg::{Fields, Kernel, Tensors};
    let threads = args.threads.max(1);
    let (one, many) = (pool(1)?, pool(threads)?);
    let big = cg_snapshot(args, [4, 4, 3])?;
    let tensors = |p: &rayon::ThreadPool| {
        median_time(9, || {
            p.install(|| std::hint::black_box(Tensors::of(&big)));
        })
    };
    let (t1, tn) = (tensors(&one), tensors(&many));
    println!(
        "tensors: {} particles, {} contacts: {:.2} ms on 1 thread, {:.2} ms on {threads} \
         (median of 9; target 10 ms: ratio {:.2})",
        big.positions.len(),
        big.contacts.len(),
        t1 * 1e3,
        tn * 1e3,
        tn / 1e-2
    );
    let small = cg_snapshot(args, [2, 2, 3])?;
    let d = 2.0 * small.radii.iter().sum::<f64>() / small.radii.len() as f64;
    for kernel in [
        Kernel::Gauss { width: 0.5 * d },
        Kernel::Lucy { width: 1.5 * d },
    ] {
        let time = |p: &rayon::ThreadPool| {
            median_time(3, || {
                p.install(|| std::hint::black_box(Fields::of(&small, kernel, [32; 3]).unwrap()));
            })
        };
        let (t1, tn) = (time(&one), time(&many));
        println!(
            "fields {:?}: {} particles, {} contacts, 32³ grid: {:.3} s on 1 thread, {:.3} s on {} (speed-up {:.2})",
            kernel,
            small.positions.len(),
            small.contacts.len(),
            t1,
            tn,
            threads,
            t1 / tn
        );
    }
    Ok(())
}

/// The cheapest and the dearest kernel of the catalogue with the benchmark's stiffness
/// (k_n = 1e5; the hysteretic law's k̂2 = 1e5, k1 = k̂2/2, kc = k1/5, so dt stays
/// within both laws' limits).
fn kernel_laws() -> [(&'static str, ContactSpec); 2] {
    let frictionless = ContactSpec {
        normal: NormalSpec::Linear(LinearSpec {
            stiffness: Some(1e5),
            damping_per_mass: Some(200.0),
            ..LinearSpec::default()
        }),
        tangential: TangentialSpec::None(Default::default()),
        ..ContactSpec::default()
    };
    let full: ContactSpec = toml::from_str(
        r#"
        [normal]
        model = "hysteretic"
        loading_stiffness = 5e4
        unloading_stiffness = 1e5
        adhesion_stiffness = 1e4
        damping_per_mass = 200.0
        [tangential]
        model = "coulomb"
        damping_ratio = 0.5
        [rolling]
        model = "coulomb"
        damping_ratio = 0.5
        [torsion]
        model = "coulomb"
        damping_ratio = 0.5
        "#,
    )
    .expect("the full law's tables are valid");
    [
        ("linear, frictionless", frictionless),
        ("hysteretic+coulomb+rolling+torsion", full),
    ]
}

fn run_kernels(args: &BenchArgs) -> Result<(), String> {
    let pool = pool(args.threads)?;
    let laws = kernel_laws();
    println!(
        "scene: periodic simple shear, phi = 0.64, dt = {LAMMPS_DT}; three alternating rounds"
    );
    println!(
        "{:>7} {:>7} {:>24} {:>24} {:>8}",
        "N", "steps", "frictionless [p-steps/s]", "full [p-steps/s]", "ratio"
    );
    for &n in &args.sizes {
        let pack = packing(&args.packings, n)?;
        let steps = args.steps_of(n, 1, 200);
        let mut ratios = Vec::new();
        for _ in 0..3 {
            let (cheap, _) = pool.install(|| run_law(&pack, &laws[0].1, steps))?;
            let (dear, _) = pool.install(|| run_law(&pack, &laws[1].1, steps))?;
            ratios.push(cheap / dear);
            println!(
                "{n:>7} {steps:>7} {cheap:>24.3e} {dear:>24.3e} {:>8.2}",
                cheap / dear
            );
        }
        println!("{n:>7} median ratio {:.2}", median(ratios));
    }
    Ok(())
}

/// Bursts of each thread count in `grainlaw bench --scaling`.
const BURSTS: usize = 10;

/// The per-burst rates (particle-steps per second, all threads together) of the scene on
/// one thread and on `threads`, the bursts of `steps` alternating (in turn first, so that
/// a drift of the machine's load falls on both). The two systems start from the same
/// packing and must end in the same state, bit for bit.
fn scaling(
    pack: &Packing,
    threads: usize,
    bursts: usize,
    steps: u64,
) -> Result<(Vec<f64>, Vec<f64>), String> {
    let (one, many) = (pool(1)?, pool(threads)?);
    let build = |pool: &rayon::ThreadPool| pool.install(|| warmed_system(pack, &lammps_contact()));
    let (mut a, mut b) = (build(&one)?, build(&many)?);
    let n = pack.particles.len() as f64;
    let burst = |pool: &rayon::ThreadPool, sys: &mut Box<dyn Rve>| {
        let t0 = Instant::now();
        pool.install(|| sys.run(steps)).map_err(|e| e.to_string())?;
        Ok::<_, String>(n * steps as f64 / t0.elapsed().as_secs_f64())
    };
    let (mut rates_one, mut rates_many) = (Vec::new(), Vec::new());
    for k in 0..bursts {
        if k % 2 == 0 {
            rates_one.push(burst(&one, &mut a)?);
            rates_many.push(burst(&many, &mut b)?);
        } else {
            rates_many.push(burst(&many, &mut b)?);
            rates_one.push(burst(&one, &mut a)?);
        }
    }
    if a.checkpoint() != b.checkpoint() {
        return Err(format!(
            "the runs on 1 and {threads} threads ended in different states: the engine's \
             results must not depend on the thread count"
        ));
    }
    Ok((rates_one, rates_many))
}

/// The median of `v` (the mean of the middle two for an even count).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

fn run_scaling(args: &BenchArgs) -> Result<(), String> {
    if args.threads < 2 {
        return Err(format!(
            "--threads {}: --scaling compares 2 or more threads with 1",
            args.threads
        ));
    }
    let t = args.threads;
    println!(
        "scene: periodic simple shear, phi = 0.64, dt = {LAMMPS_DT}; {BURSTS} alternating bursts each of 1 and {t} threads"
    );
    println!(
        "{:>7} {:>7} {:>20} {:>20} {:>15} {:>12} {:>11}",
        "N",
        "steps",
        "1 thread [p-steps/s]",
        format!("{t} threads [p-steps/s]"),
        "median ratio",
        "range",
        "best ratio"
    );
    for &n in &args.sizes {
        let pack = packing(&args.packings, n)?;
        let steps = args.steps_of(n, BURSTS, 20);
        let (one, many) = scaling(&pack, t, BURSTS, steps)?;
        let ratios: Vec<f64> = many.iter().zip(&one).map(|(m, o)| m / o).collect();
        let (lo, hi) = ratios.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &r| {
            (lo.min(r), hi.max(r))
        });
        // A shared machine's load only ever slows a burst: the fastest bursts of each
        // count are the least disturbed, and their ratio the steadiest estimate.
        let fastest = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        println!(
            "{n:>7} {steps:>7} {:>20.3e} {:>20.3e} {:>15.2} {:>12} {:>11.2}",
            median(one.clone()),
            median(many.clone()),
            median(ratios),
            format!("{lo:.2}–{hi:.2}"),
            fastest(&many) / fastest(&one)
        );
    }
    Ok(())
}

pub fn run(args: &BenchArgs) -> Result<(), String> {
    if args.cg {
        return run_cg(args);
    }
    if args.kernels {
        return run_kernels(args);
    }
    if args.scaling {
        return run_scaling(args);
    }
    let pool = pool(args.threads)?;
    println!("scene: periodic simple shear, phi = 0.64, d in [0.8, 1.2], kn = 1e5, mu = 0.5, dt = {LAMMPS_DT}");
    println!(
        "{:>7} {:>7} {:>8} {:>22} {:>22} {:>8}",
        "N", "steps", "Z", "grainlaw [p-steps/s/core]", "LAMMPS [p-steps/s/core]", "ratio"
    );
    for &n in &args.sizes {
        let pack = packing(&args.packings, n)?;
        let steps = args.steps_of(n, 1, 200);
        let (ours, z) = pool.install(|| run_grainlaw(&pack, steps))?;
        let ours = ours / args.threads.max(1) as f64;
        let theirs = if args.lammps {
            Some(run_lammps(&pack, n, steps)?)
        } else {
            None
        };
        let fmt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3e}"));
        let ratio = theirs.map(|t| ours / t);
        println!(
            "{:>7} {:>7} {:>8.3} {:>22} {:>22} {:>8}",
            n,
            steps,
            z,
            fmt(Some(ours)),
            fmt(theirs),
            ratio.map_or("—".into(), |r| format!("{r:.2}"))
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainlaw_rve::contact::{Composite, CoulombSpring, LinearSpringDashpot};

    /// The scaling benchmark's two runs, on 1 and 2 threads in alternating bursts, end
    /// in the same state (N = 8000 is shared out: the forces summed by segments on two
    /// threads); the rates are finite and positive.
    #[test]
    fn scaling_runs_end_in_the_same_state() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/packings");
        let pack = packing(&dir, 8000).unwrap();
        let (one, two) = scaling(&pack, 2, 2, 20).unwrap();
        assert_eq!((one.len(), two.len()), (2, 2));
        assert!(one.iter().chain(&two).all(|r| r.is_finite() && *r > 0.0));
    }

    /// The scene's form of the benchmark law builds exactly LAMMPS'
    /// `gran/hooke/history 1e5 NULL 200 NULL 0.5 1` (k_t = 2/7 k_n, γ_t = γ_n/2).
    #[test]
    fn lammps_contact_builds_the_lammps_law() {
        let pair = MeanPair::of_spheres(0.5, 6.0 / std::f64::consts::PI);
        let built = format!("{:?}", lammps_contact().build(&pair).unwrap());
        let expected = Composite::with_friction(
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
        );
        assert!(built.contains(&format!("{expected:?}")), "{built}");
    }
}
