//! Neighbour search: linked cells in reduced coordinates with a Verlet skin.
//!
//! Bins are laid out in reduced coordinates with a perpendicular width of at least the
//! cut-off, so the 27 surrounding bins hold every image within reach, however skewed
//! the cell (the cell's basis is reduced before each build, so skew never thins the
//! bins). The list holds each pair once, `i < j`, sorted by `(i, j)`, with the image
//! of `j` that touches `i`. Contact history is keyed by `(i, j)` and carried from the
//! old list to the new one by merging the two sorted lists: no hash map.

use crate::cell::Cell;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One neighbour pair: `r_ij = x_i − x_j − image[shift]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pair<H> {
    pub i: u32,
    pub j: u32,
    /// Index into the 27 lattice translations (see [`shift_index`]).
    pub shift: u8,
    /// |r_ij|² at the previous force evaluation (NaN when unknown), to locate the
    /// instant of touching or parting inside a step.
    pub prev_d2: f64,
    pub history: H,
}

#[cfg(test)]
impl Pair<()> {
    /// The pair (i, j) in the same image, with no history yet (for the tests of how a
    /// list is cut).
    pub(crate) fn between(i: u32, j: u32) -> Self {
        Pair {
            i,
            j,
            shift: shift_index([0, 0, 0]),
            prev_d2: f64::NAN,
            history: (),
        }
    }
}

/// The 27 lattice offsets `m ∈ {−1,0,1}³`, in the order of [`shift_index`].
pub const SHIFTS: [[i32; 3]; 27] = {
    let mut s = [[0i32; 3]; 27];
    let mut k = 0;
    while k < 27 {
        s[k] = [
            (k / 9) as i32 - 1,
            ((k / 3) % 3) as i32 - 1,
            (k % 3) as i32 - 1,
        ];
        k += 1;
    }
    s
};

pub fn shift_index(m: [i32; 3]) -> u8 {
    ((m[0] + 1) * 9 + (m[1] + 1) * 3 + (m[2] + 1)) as u8
}

/// The Cartesian translations `H m` for the 27 shifts.
pub fn image_vectors(cell: &Cell) -> [Vector3<f64>; 27] {
    let h = cell.matrix();
    let mut out = [Vector3::zeros(); 27];
    for (o, m) in out.iter_mut().zip(SHIFTS.iter()) {
        *o = h * Vector3::new(m[0] as f64, m[1] as f64, m[2] as f64);
    }
    out
}

/// Bins of the wrapped particles in reduced coordinates (a counting sort).
struct Bins {
    dims: [usize; 3],
    start: Vec<u32>,
    members: Vec<u32>,
}

impl Bins {
    fn new(reduced: &[Vector3<f64>], dims: [usize; 3]) -> Self {
        let nb = dims[0] * dims[1] * dims[2];
        let bin_of: Vec<usize> = reduced.iter().map(|s| Self::index(s, dims)).collect();
        let mut start = vec![0u32; nb + 1];
        for &b in &bin_of {
            start[b + 1] += 1;
        }
        for b in 0..nb {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; reduced.len()];
        for (p, &b) in bin_of.iter().enumerate() {
            members[fill[b] as usize] = p as u32;
            fill[b] += 1;
        }
        Self {
            dims,
            start,
            members,
        }
    }

    fn coords(s: &Vector3<f64>, dims: [usize; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            c[k] = ((s[k] * dims[k] as f64) as usize).min(dims[k] - 1);
        }
        c
    }

    fn index(s: &Vector3<f64>, dims: [usize; 3]) -> usize {
        let c = Self::coords(s, dims);
        (c[0] * dims[1] + c[1]) * dims[2] + c[2]
    }

    fn members(&self, c: [usize; 3]) -> &[u32] {
        let b = (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2];
        &self.members[self.start[b] as usize..self.start[b + 1] as usize]
    }
}

/// Find all pairs closer than `radius_i + radius_j + margin`. Positions must be wrapped
/// into the cell and every perpendicular width of the cell must exceed twice the
/// largest cut-off (checked by the caller), so each pair has at most one image in reach.
pub fn build_pairs<H: Default + Copy + Send>(
    cell: &Cell,
    x: &[Vector3<f64>],
    radius: &[f64],
    margin: f64,
    min_len: usize,
) -> Vec<Pair<H>> {
    let r_max = radius.iter().copied().fold(0.0, f64::max);
    let cutoff = 2.0 * r_max + margin;
    let widths = cell.perpendicular_widths();
    let mut dims = [1usize; 3];
    for k in 0..3 {
        dims[k] = ((widths[k] / cutoff).floor() as usize).clamp(1, 1 << 10);
    }
    let reduced: Vec<Vector3<f64>> = x.iter().map(|p| cell.to_reduced(p)).collect();
    let bins = Bins::new(&reduced, dims);
    let images = image_vectors(cell);

    let per_particle: Vec<Vec<Pair<H>>> = (0..x.len())
        .into_par_iter()
        .with_min_len(min_len)
        .map(|i| {
            let c = Bins::coords(&reduced[i], dims);
            let mut found: Vec<Pair<H>> = Vec::new();
            for o in &SHIFTS {
                let mut m = [0i32; 3];
                let mut cb = [0usize; 3];
                for k in 0..3 {
                    let raw = c[k] as i32 + o[k];
                    let n = dims[k] as i32;
                    m[k] = raw.div_euclid(n);
                    cb[k] = raw.rem_euclid(n) as usize;
                }
                // With one or two bins along an axis several offsets reach the same
                // bin, but always with different shifts: distinct images, no double count.
                let shift = shift_index(m);
                let img = images[shift as usize];
                for &j in bins.members(cb) {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let r = x[i] - x[j] - img;
                    let reach = radius[i] + radius[j] + margin;
                    if r.norm_squared() < reach * reach {
                        found.push(Pair {
                            i: i as u32,
                            j: j as u32,
                            shift,
                            prev_d2: f64::NAN,
                            history: H::default(),
                        });
                    }
                }
            }
            found.sort_unstable_by_key(|p| p.j);
            found
        })
        .collect();
    let total = per_particle.iter().map(Vec::len).sum();
    let mut pairs = Vec::with_capacity(total);
    for v in per_particle {
        pairs.extend(v);
    }
    pairs
}

/// Carry what pairs present in both lists know (history, last distance, and the
/// caller's per-pair data `old_data`) from `old` to `new`, both sorted by `(i, j)`.
pub fn carry_over<H: Copy, D: Copy + Default>(
    old: &[Pair<H>],
    old_data: &[D],
    new: &mut [Pair<H>],
) -> Vec<D> {
    let mut data = vec![D::default(); new.len()];
    let mut k = 0;
    for (p, d) in new.iter_mut().zip(data.iter_mut()) {
        while k < old.len() && (old[k].i, old[k].j) < (p.i, p.j) {
            k += 1;
        }
        if k < old.len() && (old[k].i, old[k].j) == (p.i, p.j) {
            p.history = old[k].history;
            p.prev_d2 = old[k].prev_d2;
            *d = old_data[k];
        }
    }
    data
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Brute force over all pairs and all 27 images.
    fn brute(cell: &Cell, x: &[Vector3<f64>], radius: &[f64], margin: f64) -> Vec<(u32, u32, u8)> {
        let images = image_vectors(cell);
        let mut out = Vec::new();
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                for (s, img) in images.iter().enumerate() {
                    let reach = radius[i] + radius[j] + margin;
                    if (x[i] - x[j] - img).norm_squared() < reach * reach {
                        out.push((i as u32, j as u32, s as u8));
                    }
                }
            }
        }
        out
    }

    #[test]
    fn linked_cells_find_the_same_pairs_as_brute_force_in_a_skewed_cell() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        for &(tilt, n) in &[(0.0, 300), (0.45, 300), (0.3, 40)] {
            let l = 8.0;
            let cell = Cell::new(nalgebra::Matrix3::new(
                l,
                tilt * l,
                0.1,
                0.0,
                l,
                -0.2 * l,
                0.0,
                0.0,
                l,
            ))
            .unwrap();
            let x: Vec<_> = (0..n)
                .map(|_| {
                    let s = Vector3::new(
                        rng.random::<f64>(),
                        rng.random::<f64>(),
                        rng.random::<f64>(),
                    );
                    cell.to_cartesian(&s)
                })
                .collect();
            let radius: Vec<f64> = (0..n).map(|_| 0.4 + 0.4 * rng.random::<f64>()).collect();
            let got: Vec<_> = build_pairs::<()>(&cell, &x, &radius, 0.3, 64)
                .iter()
                .map(|p| (p.i, p.j, p.shift))
                .collect();
            assert_eq!(got, brute(&cell, &x, &radius, 0.3), "tilt {tilt}");
        }
    }
}
