//! Random, non-overlapping initial packings in a cubic periodic cell.

use crate::scene::{Distribution, ParticleSpec};
use grainlaw_rve::packing::Packing;
use grainlaw_rve::{Cell, Particles};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Radii drawn from the scene's size distribution.
pub fn radii(spec: &ParticleSpec, rng: &mut Xoshiro256PlusPlus) -> Vec<f64> {
    let n = spec.count;
    match spec.distribution {
        Distribution::Uniform => {
            // Mean radius r̄ = (r_min + r_max)/2 with r_max = w r_min.
            let r_min = 2.0 * spec.radius / (1.0 + spec.size_ratio);
            let r_max = spec.size_ratio * r_min;
            (0..n).map(|_| rng.random_range(r_min..=r_max)).collect()
        }
        Distribution::Lognormal => (0..n)
            .map(|_| {
                // Box–Muller, cut at ±3σ.
                let z = loop {
                    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
                    let u2: f64 = rng.random();
                    let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                    if z.abs() <= 3.0 {
                        break z;
                    }
                };
                spec.radius * (spec.sigma * z).exp()
            })
            .collect(),
        Distribution::Discrete => {
            let total: f64 = spec.fractions.iter().sum();
            // Exact counts by largest remainder, then a shuffle-free interleave.
            let mut counts: Vec<usize> = spec
                .fractions
                .iter()
                .map(|f| (f / total * n as f64).floor() as usize)
                .collect();
            let mut left = n - counts.iter().sum::<usize>();
            let mut order: Vec<usize> = (0..counts.len()).collect();
            order.sort_by(|&a, &b| {
                let rem = |k: usize| spec.fractions[k] / total * n as f64 - counts[k] as f64;
                rem(b).total_cmp(&rem(a))
            });
            for k in order {
                if left == 0 {
                    break;
                }
                counts[k] += 1;
                left -= 1;
            }
            spec.radii
                .iter()
                .zip(counts)
                .flat_map(|(&r, c)| std::iter::repeat_n(r, c))
                .collect()
        }
    }
}

/// Random sequential insertion at volume fraction `phi` (largest spheres first), with
/// a cell grid for the overlap test. Fails with the reached count if the cell is too
/// crowded to insert at random.
pub fn random_packing(spec: &ParticleSpec, phi: f64, seed: u64) -> Result<Packing, String> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut r = radii(spec, &mut rng);
    r.sort_by(|a, b| b.total_cmp(a));
    let solid: f64 = r.iter().map(|&x| grainlaw_cg::sphere_volume(x)).sum();
    let side = (solid / phi).cbrt();
    let r_max = r[0];
    let bins = ((side / (2.0 * r_max)).floor() as usize).max(1);
    let bin_of = |x: f64| ((x / side * bins as f64) as usize).min(bins - 1);
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); bins * bins * bins];
    let mut placed: Vec<Vector3<f64>> = Vec::with_capacity(r.len());
    let index = |a: usize, b: usize, c: usize| (a * bins + b) * bins + c;
    for (k, &rk) in r.iter().enumerate() {
        let mut ok = false;
        for _ in 0..10_000 {
            let x = Vector3::new(
                rng.random::<f64>() * side,
                rng.random::<f64>() * side,
                rng.random::<f64>() * side,
            );
            let b = [bin_of(x.x), bin_of(x.y), bin_of(x.z)];
            let mut free = true;
            // With fewer than three bins the offsets repeat a bin: checked twice, harmless.
            'search: for da in [bins - 1, 0, 1] {
                for db in [bins - 1, 0, 1] {
                    for dc in [bins - 1, 0, 1] {
                        let cell =
                            index((b[0] + da) % bins, (b[1] + db) % bins, (b[2] + dc) % bins);
                        for &j in &grid[cell] {
                            let mut d = x - placed[j];
                            d = d.map(|c| c - side * (c / side).round());
                            if d.norm() < rk + r[j] {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                grid[index(b[0], b[1], b[2])].push(k);
                placed.push(x);
                ok = true;
                break;
            }
        }
        if !ok {
            return Err(format!(
                "random insertion stalled at sphere {k} of {} at preparation.initial_volume_fraction = {phi}; \
                 use a lower value (0.3 works for w <= 3)",
                r.len()
            ));
        }
    }
    let mut particles = Particles::default();
    for (x, &rk) in placed.iter().zip(&r) {
        particles.push(*x, rk, spec.density);
    }
    let cell = Cell::orthogonal(side, side, side).ok_or("degenerate cell")?;
    Ok(Packing { particles, cell })
}
