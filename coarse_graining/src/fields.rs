//! Coarse-grained fields on a grid over the periodic cell (Weinhart et al. 2012,
//! "From discrete particles to continuum fields near a boundary", and MercuryCG).
//!
//! Each particle contributes its mass, momentum, kinetic stress, volume and fabric at
//! its centre; each contact contributes `−l ⊗ f` spread uniformly along its branch
//! line, from the centre of j's touching image to the centre of i. The grid lives in
//! reduced coordinates, so triclinic cells work as they are, and every periodic image
//! within the kernel's support is visited (the support may exceed the cell).
//!
//! The kernel is sampled at the grid points and each source's weights are normalised to
//! sum to one over the grid, so the grid is exactly conservative: Σ_k field_k ΔV equals
//! the cell total at any resolution. How far the raw samples were from that (the grid's
//! quadrature error for this kernel width) is reported as `kernel_sampling_error`.

use crate::invariants::{mean_stress, six, sym};
use crate::tensors::sphere_volume;
use crate::Snapshot;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// A coarse-graining kernel. Both are normalised in 3D over their support.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kernel {
    /// Gaussian of standard deviation `width`, cut at 3·width.
    Gauss { width: f64 },
    /// Lucy's polynomial of support radius `width` (MercuryCG's default).
    Lucy { width: f64 },
}

impl Kernel {
    /// Parses `gauss:W` or `lucy:W`.
    pub fn parse(text: &str) -> Result<Kernel, String> {
        let (name, w) = text
            .split_once(':')
            .ok_or_else(|| format!("--field `{text}`: expected gauss:WIDTH or lucy:WIDTH"))?;
        let width: f64 = w
            .trim()
            .parse()
            .map_err(|_| format!("--field `{text}`: width `{w}` is not a number"))?;
        if !(width.is_finite() && width > 0.0) {
            return Err(format!(
                "--field `{text}`: width = {width} is invalid; valid range: > 0"
            ));
        }
        match name.trim() {
            "gauss" => Ok(Kernel::Gauss { width }),
            "lucy" => Ok(Kernel::Lucy { width }),
            other => Err(format!(
                "--field `{text}`: unknown kernel `{other}`; valid: gauss, lucy"
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Kernel::Gauss { .. } => "gauss",
            Kernel::Lucy { .. } => "lucy",
        }
    }

    pub fn width(&self) -> f64 {
        match *self {
            Kernel::Gauss { width } | Kernel::Lucy { width } => width,
        }
    }

    /// Radius beyond which the kernel is zero.
    pub fn support(&self) -> f64 {
        match *self {
            Kernel::Gauss { width } => 3.0 * width,
            Kernel::Lucy { width } => width,
        }
    }

    /// Kernel value at distance `r`, normalised so that its integral over space is 1.
    pub fn value(&self, r: f64) -> f64 {
        self.sampler().at_squared(r * r)
    }

    /// The kernel with its normalisation computed once, for evaluation in loops.
    pub fn sampler(&self) -> Sampler {
        match *self {
            Kernel::Gauss { width } => {
                let c = 3.0 * width;
                // Mass of the full Gaussian inside radius c (Weinhart et al. 2012).
                let x = c / (std::f64::consts::SQRT_2 * width);
                let inside = libm::erf(x) - (2.0 / PI).sqrt() * (c / width) * (-x * x).exp();
                Sampler {
                    kernel: *self,
                    support2: c * c,
                    norm: 1.0 / ((2.0 * PI * width * width).powf(1.5) * inside),
                    scale: 1.0 / (2.0 * width * width),
                }
            }
            Kernel::Lucy { width: c } => Sampler {
                kernel: *self,
                support2: c * c,
                norm: 105.0 / (16.0 * PI * c * c * c),
                scale: 1.0 / c,
            },
        }
    }
}

/// A kernel ready for evaluation: normalisation and scales precomputed.
#[derive(Clone, Copy, Debug)]
pub struct Sampler {
    kernel: Kernel,
    support2: f64,
    norm: f64,
    scale: f64,
}

impl Sampler {
    /// Kernel value at squared distance `r2`.
    #[inline]
    pub fn at_squared(&self, r2: f64) -> f64 {
        if r2 >= self.support2 {
            return 0.0;
        }
        match self.kernel {
            Kernel::Gauss { .. } => self.norm * (-r2 * self.scale).exp(),
            Kernel::Lucy { .. } => {
                let x = r2.sqrt() * self.scale;
                self.norm * (1.0 + 3.0 * x) * (1.0 - x).powi(3)
            }
        }
    }
}

/// Names of the field components, in storage order.
pub const FIELD_NAMES: [&str; 23] = [
    "density",
    "volume_fraction",
    "momentum_x",
    "momentum_y",
    "momentum_z",
    "stress_kinetic_xx",
    "stress_kinetic_yy",
    "stress_kinetic_zz",
    "stress_kinetic_yz",
    "stress_kinetic_xz",
    "stress_kinetic_xy",
    "fabric_xx",
    "fabric_yy",
    "fabric_zz",
    "fabric_yz",
    "fabric_xz",
    "fabric_xy",
    "stress_contact_xx",
    "stress_contact_yy",
    "stress_contact_zz",
    "stress_contact_yz",
    "stress_contact_xz",
    "stress_contact_xy",
];

/// Unit of each field component (SI, by name).
pub fn field_unit(name: &str) -> &'static str {
    match name {
        "density" => "kg m-3",
        "volume_fraction" => "1",
        n if n.starts_with("momentum") => "kg m-2 s-1",
        n if n.starts_with("stress") => "Pa",
        _ => "1",
    }
}

const NC: usize = FIELD_NAMES.len();
/// Components a particle spreads from its centre (density … fabric).
const PARTICLE_PART: usize = 17;
const KINETIC_OFFSET: usize = 5;
/// Where the contact stress, spread along branch lines, starts.
const CONTACT_OFFSET: usize = 17;

/// Fields of one snapshot on an `nx × ny × nz` grid.
#[derive(Clone, Debug)]
pub struct Fields {
    pub shape: [usize; 3],
    pub kernel: Kernel,
    pub cell: Matrix3<f64>,
    /// `data[c][(ix * ny + iy) * nz + iz]` for component `c` of [`FIELD_NAMES`].
    pub data: Vec<Vec<f64>>,
    /// Largest |Σ_k φ(x_k − x_s) ΔV − 1| over the sources before normalisation.
    pub kernel_sampling_error: f64,
}

/// One contribution: a point in space and the values it spreads.
struct Source {
    x: Vector3<f64>,
    offset: usize,
    values: [f64; PARTICLE_PART],
    len: usize,
}

impl Fields {
    pub fn cell_volume(&self) -> f64 {
        self.cell.determinant()
    }

    pub fn point_volume(&self) -> f64 {
        self.cell_volume() / (self.shape[0] * self.shape[1] * self.shape[2]) as f64
    }

    /// `Σ_k field_k ΔV` of one component: the cell total it represents.
    pub fn integral(&self, component: &str) -> f64 {
        let c = FIELD_NAMES
            .iter()
            .position(|&n| n == component)
            .unwrap_or_else(|| panic!("no field `{component}`"));
        self.data[c].iter().sum::<f64>() * self.point_volume()
    }

    /// The total stress (kinetic + contact) at grid point `k`.
    pub fn stress_at(&self, k: usize) -> Matrix3<f64> {
        crate::invariants::from_six(&std::array::from_fn(|a| {
            self.data[KINETIC_OFFSET + a][k] + self.data[CONTACT_OFFSET + a][k]
        }))
    }

    /// Spatial spread of the mean stress over its mean, `std(p_k)/mean(p_k)`: the
    /// homogeneity figure of an RVE (0 for a perfectly homogeneous one).
    pub fn homogeneity(&self) -> f64 {
        let m = self.data[0].len();
        let p: Vec<f64> = (0..m).map(|k| mean_stress(&self.stress_at(k))).collect();
        let mean = p.iter().sum::<f64>() / m as f64;
        let var = p.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / m as f64;
        if mean != 0.0 {
            var.sqrt() / mean.abs()
        } else {
            0.0
        }
    }

    /// Coarse-grains `s` with `kernel` on a grid of `shape` points (cell-centred in
    /// reduced coordinates). Parallel over planes of the grid; the result does not
    /// depend on the number of threads.
    pub fn of(s: &Snapshot, kernel: Kernel, shape: [usize; 3]) -> Result<Fields, String> {
        if shape.contains(&0) {
            return Err(format!(
                "--grid {:?}: every dimension must be at least 1",
                shape
            ));
        }
        let sources = sources(s, kernel);
        let h = s.cell;
        let h_inv = h
            .try_inverse()
            .ok_or_else(|| "the cell matrix is singular".to_string())?;
        let support = kernel.support();
        // Reduced extent of the support sphere along each axis: c·|row a of H⁻¹|.
        let extent = Vector3::from_fn(|a, _| support * h_inv.row(a).norm());
        let n = Vector3::new(shape[0] as f64, shape[1] as f64, shape[2] as f64);
        let dv = h.determinant().abs() / (n.x * n.y * n.z);

        // The grid indices (unbounded: images included) each source touches, and its
        // normalisation.
        struct Reach {
            lo: [i64; 3],
            hi: [i64; 3],
            scale: f64,
            raw_error: f64,
        }
        let grid = Grid {
            h,
            h_inv,
            n,
            kernel: kernel.sampler(),
        };
        let reaches: Vec<Reach> = sources
            .par_iter()
            .map(|src| {
                let sr = h_inv * src.x;
                let lo = std::array::from_fn(|a| ((sr[a] - extent[a]) * n[a] - 0.5).ceil() as i64);
                let hi = std::array::from_fn(|a| ((sr[a] + extent[a]) * n[a] - 0.5).floor() as i64);
                let mut total = 0.0;
                grid.for_each_point(&src.x, lo, hi, |_, _, w| total += w);
                let raw = total * dv;
                Reach {
                    lo,
                    hi,
                    scale: if total > 0.0 { 1.0 / (total * dv) } else { 0.0 },
                    raw_error: (raw - 1.0).abs(),
                }
            })
            .collect();
        if let Some(bad) = reaches.iter().position(|r| r.scale == 0.0) {
            return Err(format!(
                "kernel width {} is too narrow for the grid {:?}: a source at {:?} falls \
                 between grid points (use a wider kernel or a finer grid)",
                kernel.width(),
                shape,
                sources[bad].x.as_slice()
            ));
        }
        // Which sources touch each x-plane (CSR), in source order.
        let nx = shape[0] as i64;
        let mut plane_sources: Vec<Vec<u32>> = vec![Vec::new(); shape[0]];
        for (idx, r) in reaches.iter().enumerate() {
            let planes = (r.hi[0] - r.lo[0] + 1).min(nx);
            for di in 0..planes {
                plane_sources[(r.lo[0] + di).rem_euclid(nx) as usize].push(idx as u32);
            }
        }
        let (ny, nz) = (shape[1], shape[2]);
        let planes: Vec<Vec<f64>> = plane_sources
            .par_iter()
            .enumerate()
            .map(|(ix, list)| {
                let mut plane = vec![0.0; NC * ny * nz];
                for &idx in list {
                    let (src, r) = (&sources[idx as usize], &reaches[idx as usize]);
                    // Only the unbounded x-indices that land on this plane.
                    let first = r.lo[0] + (ix as i64 - r.lo[0]).rem_euclid(nx);
                    let mut i = first;
                    while i <= r.hi[0] {
                        let (lo, hi) = ([i, r.lo[1], r.lo[2]], [i, r.hi[1], r.hi[2]]);
                        grid.for_each_point(&src.x, lo, hi, |j, k, w| {
                            let cell = (j.rem_euclid(ny as i64) as usize) * nz
                                + k.rem_euclid(nz as i64) as usize;
                            let w = w * r.scale;
                            for (a, v) in src.values[..src.len].iter().enumerate() {
                                plane[(src.offset + a) * ny * nz + cell] += w * v;
                            }
                        });
                        i += nx;
                    }
                }
                plane
            })
            .collect();
        let m = ny * nz;
        let mut data = vec![vec![0.0; shape[0] * m]; NC];
        for (ix, plane) in planes.iter().enumerate() {
            for (c, comp) in data.iter_mut().enumerate() {
                comp[ix * m..(ix + 1) * m].copy_from_slice(&plane[c * m..(c + 1) * m]);
            }
        }
        // Densities: the values were extensive (mass, volume, V·stress, ...); the
        // normalised weights already carry 1/ΔV.
        let kernel_sampling_error = reaches.iter().map(|r| r.raw_error).fold(0.0, f64::max);
        Ok(Fields {
            shape,
            kernel,
            cell: h,
            data,
            kernel_sampling_error,
        })
    }
}

/// The grid in reduced coordinates and the kernel sampled on it.
struct Grid {
    h: Matrix3<f64>,
    h_inv: Matrix3<f64>,
    n: Vector3<f64>,
    kernel: Sampler,
}

impl Grid {
    /// Calls `f(j, k, w)` for every grid point (unbounded indices, so periodic images
    /// are distinct points) in the index box `lo..=hi` where the kernel centred at `x`
    /// is positive.
    fn for_each_point(
        &self,
        x: &Vector3<f64>,
        lo: [i64; 3],
        hi: [i64; 3],
        mut f: impl FnMut(i64, i64, f64),
    ) {
        let sr = self.h_inv * x;
        let n = self.n;
        for i in lo[0]..=hi[0] {
            for j in lo[1]..=hi[1] {
                for k in lo[2]..=hi[2] {
                    let g = Vector3::new(
                        (i as f64 + 0.5) / n.x,
                        (j as f64 + 0.5) / n.y,
                        (k as f64 + 0.5) / n.z,
                    );
                    let w = self.kernel.at_squared((self.h * (g - sr)).norm_squared());
                    if w > 0.0 {
                        f(j, k, w);
                    }
                }
            }
        }
    }
}

/// Particle and contact sources of a snapshot.
fn sources(s: &Snapshot, kernel: Kernel) -> Vec<Source> {
    let n = s.positions.len();
    let vp: Vec<f64> = s.radii.iter().map(|&r| sphere_volume(r)).collect();
    let mut fabric = vec![Matrix3::zeros(); n];
    for c in &s.contacts {
        let l = c.branch.norm();
        if l > 0.0 {
            let nn = c.branch * c.branch.transpose() / (l * l);
            fabric[c.i] += nn;
            fabric[c.j] += nn;
        }
    }
    let mut out = Vec::with_capacity(n + 4 * s.contacts.len());
    for p in 0..n {
        let m = s.masses[p];
        let v = s.velocities.get(p).copied().unwrap_or_default();
        let mut values = [0.0; PARTICLE_PART];
        values[0] = m;
        values[1] = vp[p];
        values[2..5].copy_from_slice((v * m).as_slice());
        values[5..11].copy_from_slice(&six(&(-(v * v.transpose()) * m)));
        values[11..17].copy_from_slice(&six(&(fabric[p] * vp[p])));
        out.push(Source {
            x: s.positions[p],
            offset: 0,
            values,
            len: PARTICLE_PART,
        });
    }
    // The branch line is cut into segments no longer than a quarter of the kernel
    // width, each carrying its share at its midpoint.
    let step = 0.25 * kernel.width();
    for c in &s.contacts {
        let l = c.branch.norm();
        let segments = ((l / step).ceil() as usize).max(1);
        let total = six(&sym(&(-(c.branch * c.force.transpose()))));
        let xi = s.positions[c.i];
        for k in 0..segments {
            let t = (k as f64 + 0.5) / segments as f64;
            let mut values = [0.0; PARTICLE_PART];
            for a in 0..6 {
                values[a] = total[a] / segments as f64;
            }
            out.push(Source {
                x: xi - c.branch * t,
                offset: CONTACT_OFFSET,
                values,
                len: 6,
            });
        }
    }
    out
}
