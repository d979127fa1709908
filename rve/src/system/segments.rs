//! The pair list cut into segments for the per-particle force sums, so that threads
//! can scatter forces without a second pass over the pairs.
//!
//! A segment is a fixed run of [`SEGMENT`] pairs (whole blocks of the dissipation and
//! virial sums). It owns the particles from its first pair's `i` up to the next
//! segment's, and its task adds its pairs' forces to them directly, in pair order.
//! What its pairs give to particles it does not own (the cross entries: a `j` beyond
//! its particles, or the one `i` whose pairs continue from the segment before) is
//! added after every segment is done, as a sum of its own in pair order. A particle's
//! force is therefore (its own segment's sum) + (its cross sum), whatever the number of
//! threads: the cut depends on the pair list alone.
//!
//! A step that is not shared out ([`super::Options::parallel_min_pairs`]) is one
//! segment with no cross entries: the plain sum in pair order of the pass before
//! segments.

use super::forces::BLOCK;
use crate::contact::PairForce;
use crate::neighbor::Pair;
use nalgebra::Vector3;

/// Pairs per segment of a shared-out step: 8 blocks, small enough that 2 threads share
/// N = 8000 (36 500 pairs, 18 segments) evenly, large enough that a segment's
/// particles form a compact region along the space-filling curve: a quarter of the
/// pairs have a cross entry (measured on the benchmark's packings, N = 8000 and
/// 64 000: 25.6 % and 25.5 %).
pub(super) const SEGMENT: usize = 8 * BLOCK;

/// The segments of one pair list and their cross entries.
#[derive(Clone, Debug, Default)]
pub(super) struct Segments {
    /// Pairs per segment (the whole list when the step is not shared out).
    pub(super) len: usize,
    /// The first particle each segment owns, then the number of particles.
    pub(super) first: Vec<u32>,
    /// The particles with cross entries, in increasing order.
    cross: Vec<u32>,
    /// The cross entries in pair order: `2 k` if the particle is `i` of pair `k`,
    /// `2 k + 1` if it is `j`.
    entries: Vec<u32>,
    /// For each entry, its particle's index in `cross`.
    slot: Vec<u32>,
    /// Each cross particle's sums of force and torque (scratch of every step).
    sums: Vec<[Vector3<f64>; 2]>,
}

impl Segments {
    /// The segments of `pairs` (sorted by `(i, j)`) over `n` particles: one if the step
    /// is not `shared` out.
    pub(super) fn new<H>(n: usize, pairs: &[Pair<H>], shared: bool) -> Self {
        let len = if shared { SEGMENT } else { pairs.len().max(1) };
        let mut first: Vec<u32> = pairs.iter().step_by(len).map(|p| p.i).collect();
        if first.is_empty() {
            first.push(0);
        }
        first[0] = 0;
        first.push(n as u32);
        let mut found: Vec<(u32, u32)> = Vec::new();
        for (s, segment) in pairs.chunks(len).enumerate() {
            let owned = first[s]..first[s + 1];
            for (k, p) in (s * len..).zip(segment) {
                let k = k as u32;
                if !owned.contains(&p.i) {
                    found.push((p.i, 2 * k));
                }
                if !owned.contains(&p.j) {
                    found.push((p.j, 2 * k + 1));
                }
            }
        }
        let mut cross: Vec<u32> = found.iter().map(|&(particle, _)| particle).collect();
        cross.sort_unstable();
        cross.dedup();
        let slot = found
            .iter()
            .map(|&(particle, _)| cross.partition_point(|&q| q < particle) as u32)
            .collect();
        Self {
            len,
            first,
            sums: vec![[Vector3::zeros(); 2]; cross.len()],
            cross,
            entries: found.into_iter().map(|(_, e)| e).collect(),
            slot,
        }
    }

    /// Add each particle's cross entries of `pair_force` to its sums: their own sum in
    /// pair order, then added, so that no thread's order enters. The entries are read
    /// in pair order (the per-pair forces stream; at N = 64 000 they are 21 MB), the
    /// sums they go to are the smaller array.
    pub(super) fn add_cross(
        &mut self,
        pair_force: &[PairForce],
        force: &mut [Vector3<f64>],
        torque: &mut [Vector3<f64>],
    ) {
        self.sums.fill([Vector3::zeros(); 2]);
        for (&e, &c) in self.entries.iter().zip(&self.slot) {
            let o = &pair_force[(e >> 1) as usize];
            let [f, t] = &mut self.sums[c as usize];
            if e & 1 == 0 {
                *f += o.force;
                *t += o.torque_i;
            } else {
                *f -= o.force;
                *t += o.torque_j;
            }
        }
        for (&q, [f, t]) in self.cross.iter().zip(&self.sums) {
            force[q as usize] += f;
            torque[q as usize] += t;
        }
    }

    /// Blocks of [`BLOCK`] pairs per segment.
    pub(super) fn blocks(&self) -> usize {
        self.len.div_ceil(BLOCK)
    }

    /// The number of segments.
    #[cfg(test)]
    fn count(&self) -> usize {
        self.first.len() - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(i: u32, j: u32) -> Pair<()> {
        Pair {
            i,
            j,
            shift: 13,
            prev_d2: f64::NAN,
            history: (),
        }
    }

    /// Every pair's two ends are either owned by its segment or a cross entry, once;
    /// the owned ranges tile the particles.
    #[test]
    fn every_end_of_every_pair_is_owned_or_crossed_once() {
        // 3 pairs per particle i (to i+1, i+5, i+40 mod n, kept i < j), sorted.
        let n = 3000u32;
        let mut pairs: Vec<Pair<()>> = (0..n)
            .flat_map(|i| [1, 5, 40].map(move |d| (i, (i + d) % n)))
            .map(|(a, b)| pair(a.min(b), a.max(b)))
            .collect();
        pairs.sort_by_key(|p| (p.i, p.j));
        let s = Segments::new(n as usize, &pairs, true);
        assert_eq!(s.count(), pairs.len().div_ceil(SEGMENT));
        assert_eq!((s.first[0], *s.first.last().unwrap()), (0, n));
        assert!(s.first.windows(2).all(|w| w[0] <= w[1]));
        let mut ends = vec![0u32; 2 * pairs.len()];
        assert!(s.entries.windows(2).all(|w| w[0] < w[1]), "pair order");
        assert!(s.cross.windows(2).all(|w| w[0] < w[1]));
        for (&e, &c) in s.entries.iter().zip(&s.slot) {
            let q = &pairs[(e >> 1) as usize];
            assert_eq!(if e & 1 == 0 { q.i } else { q.j }, s.cross[c as usize]);
            ends[e as usize] += 1;
        }
        for (k, q) in pairs.iter().enumerate() {
            let owned = s.first[k / SEGMENT]..s.first[k / SEGMENT + 1];
            ends[2 * k] += owned.contains(&q.i) as u32;
            ends[2 * k + 1] += owned.contains(&q.j) as u32;
        }
        assert!(ends.iter().all(|&c| c == 1));
        assert!(!s.cross.is_empty());
    }

    /// A step not shared out is one segment that owns everything.
    #[test]
    fn an_unshared_list_is_one_segment_without_cross_entries() {
        let pairs = vec![pair(0, 1), pair(0, 7), pair(3, 9)];
        let s = Segments::new(10, &pairs, false);
        assert_eq!((s.count(), s.first.clone()), (1, vec![0, 10]));
        assert!(s.cross.is_empty() && s.entries.is_empty());
        let empty = Segments::new(10, &[] as &[Pair<()>], true);
        assert_eq!((empty.count(), empty.first.clone()), (1, vec![0, 10]));
    }
}
