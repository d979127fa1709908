//! The pair list cut into segments for the per-particle force sums, so that threads
//! can scatter forces without a second pass over the pairs.
//!
//! A segment is a run of [`SEGMENT`] pairs, or a 32nd of a longer list (whole blocks
//! of the dissipation and virial sums). It owns the particles from its first pair's `i` up to the next
//! segment's, and its task adds its pairs' forces to them directly, in pair order.
//! What its pairs give to particles it does not own (the cross entries: a `j` beyond
//! its particles, or the one `i` whose pairs continue from the segment before) it
//! writes in pair order into its own range of a compact array; once every segment is
//! done, those are summed per particle in pair order and added. A particle's force is
//! therefore (its own segment's sum) + (its cross sum), whatever the number of
//! threads: the cut depends on the pair list alone.
//!
//! A step that is not shared out ([`super::Options::parallel_min_pairs`]) is one
//! segment with no cross entries: the plain sum in pair order of the pass before
//! segments.

use super::forces::BLOCK;
use crate::neighbor::Pair;
use nalgebra::Vector3;

/// Pairs per segment of a shared-out step: 8 blocks, small enough that 2 threads share
/// N = 8000 (36 500 pairs, 18 segments) evenly, large enough that a segment's
/// particles form a compact region along the space-filling curve: a quarter of the
/// pairs have a cross entry (measured on the benchmark's packings, N = 8000 and
/// 64 000: 25.6 % and 25.5 %).
pub(super) const SEGMENT: usize = 8 * BLOCK;

/// A longer list is cut into segments of a 32nd of its pairs (up to [`MAX_SEGMENT`]):
/// the larger a segment's region, the fewer of its pairs reach out of it (a surface
/// against a volume), and once the particles outgrow the caches every cross entry is
/// a scattered write and a scattered sum. Measured at N = 64 000 (292 000 pairs,
/// segments of 9216): +6 % on one thread against segments of 2048 (BENCHMARKS.md,
/// session 21); 32 segments still share 2 threads evenly.
const LIST_SHARE: usize = 32;

/// The longest segment: 64 blocks, so that a list of a million pairs still has 61
/// segments for the threads of a larger machine.
const MAX_SEGMENT: usize = 64 * BLOCK;

/// A cross entry: the force and the torque its particle receives from one pair.
pub(super) type Given = [Vector3<f64>; 2];

/// The segments of one pair list and their cross entries.
#[derive(Clone, Debug, Default)]
pub(super) struct Segments {
    /// Pairs per segment (the whole list when the step is not shared out).
    len: usize,
    /// The first particle each segment owns, then the number of particles.
    first: Vec<u32>,
    /// The first cross entry of each segment, then the number of entries.
    start: Vec<u32>,
    /// The particles with cross entries, in increasing order.
    cross: Vec<u32>,
    /// For each cross entry (in pair order, a pair's `i` before its `j`), its
    /// particle's index in `cross`.
    slot: Vec<u32>,
    /// The cross entries, written by the segments' tasks every step.
    given: Vec<Given>,
    /// Each cross particle's sums of force and torque (scratch of every step).
    sums: Vec<Given>,
}

/// Where the segments of a list begin, for the tasks that share them out.
#[derive(Clone, Copy)]
pub(super) struct Cut<'a> {
    /// Pairs per segment.
    pub(super) len: usize,
    /// The first particle each segment owns, then the number of particles.
    pub(super) first: &'a [u32],
    /// The first cross entry of each segment, then the number of entries.
    pub(super) start: &'a [u32],
}

impl Cut<'_> {
    /// Blocks of [`BLOCK`] pairs per segment.
    pub(super) fn blocks(&self) -> usize {
        self.len.div_ceil(BLOCK)
    }
}

impl Segments {
    /// The segments of `pairs` (sorted by `(i, j)`) over `n` particles: one if the step
    /// is not `shared` out.
    pub(super) fn new<H>(n: usize, pairs: &[Pair<H>], shared: bool) -> Self {
        let len = if shared {
            (pairs.len() / LIST_SHARE)
                .div_ceil(BLOCK)
                .clamp(SEGMENT / BLOCK, MAX_SEGMENT / BLOCK)
                * BLOCK
        } else {
            pairs.len().max(1)
        };
        let mut first: Vec<u32> = pairs.iter().step_by(len).map(|p| p.i).collect();
        if first.is_empty() {
            first.push(0);
        }
        first[0] = 0;
        first.push(n as u32);
        // The particle of each cross entry, in pair order.
        let mut found: Vec<u32> = Vec::new();
        let mut start = vec![0u32];
        for (s, segment) in pairs.chunks(len).enumerate() {
            // i ≥ first[s] by the cut and j > i: an end not owned is beyond the end.
            let end = first[s + 1];
            for p in segment {
                found.extend([p.i, p.j].into_iter().filter(|&q| q >= end));
            }
            start.push(found.len() as u32);
        }
        // An empty list is one segment with no pairs.
        start.resize(first.len(), found.len() as u32);
        let mut cross = found.clone();
        cross.sort_unstable();
        cross.dedup();
        let slot = found
            .iter()
            .map(|&particle| cross.partition_point(|&q| q < particle) as u32)
            .collect();
        Self {
            len,
            first,
            start,
            sums: vec![[Vector3::zeros(); 2]; cross.len()],
            given: vec![[Vector3::zeros(); 2]; found.len()],
            cross,
            slot,
        }
    }

    /// The cut, and the array of cross entries its tasks write.
    pub(super) fn tasks(&mut self) -> (Cut<'_>, &mut [Given]) {
        let cut = Cut {
            len: self.len,
            first: &self.first,
            start: &self.start,
        };
        (cut, &mut self.given)
    }

    /// Add each particle's cross entries to its force and torque: their own sum in
    /// pair order, then added, so that no thread's order enters. The entries are read
    /// in pair order from their compact array, the sums they go to are the smaller
    /// array.
    pub(super) fn add_cross(&mut self, force: &mut [Vector3<f64>], torque: &mut [Vector3<f64>]) {
        self.sums.fill([Vector3::zeros(); 2]);
        for (&c, [f, t]) in self.slot.iter().zip(&self.given) {
            let [fs, ts] = &mut self.sums[c as usize];
            *fs += f;
            *ts += t;
        }
        for (&q, [f, t]) in self.cross.iter().zip(&self.sums) {
            force[q as usize] += f;
            torque[q as usize] += t;
        }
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

    /// Every pair's two ends are either owned by its segment or its segment's next
    /// cross entry, in pair order, as the tasks walk them; the owned ranges tile the
    /// particles.
    #[test]
    fn every_end_of_every_pair_is_owned_or_crossed_once() {
        // 3 pairs per particle i (to i+1, i+5, i+40 mod n, kept i < j), sorted.
        let n = 3000u32;
        let mut pairs: Vec<Pair<()>> = (0..n)
            .flat_map(|i| [1, 5, 40].map(move |d| (i, (i + d) % n)))
            .map(|(a, b)| Pair::between(a.min(b), a.max(b)))
            .collect();
        pairs.sort_by_key(|p| (p.i, p.j));
        let s = Segments::new(n as usize, &pairs, true);
        assert_eq!(s.count(), pairs.len().div_ceil(SEGMENT));
        assert_eq!((s.first[0], *s.first.last().unwrap()), (0, n));
        assert!(s.first.windows(2).all(|w| w[0] <= w[1]));
        assert!(s.cross.windows(2).all(|w| w[0] < w[1]));
        let mut entry = 0;
        for (k, q) in pairs.iter().enumerate() {
            let seg = k / SEGMENT;
            let owned = s.first[seg]..s.first[seg + 1];
            if k % SEGMENT == 0 {
                assert_eq!(
                    entry, s.start[seg] as usize,
                    "segment {seg} starts its entries"
                );
            }
            for end in [q.i, q.j] {
                if owned.contains(&end) {
                    continue;
                }
                assert!(
                    end >= owned.end,
                    "pair {k}: {end} before segment {seg}'s particles"
                );
                assert_eq!(s.cross[s.slot[entry] as usize], end, "entry {entry}");
                entry += 1;
            }
        }
        assert_eq!(entry, *s.start.last().unwrap() as usize);
        assert_eq!((s.slot.len(), s.given.len()), (entry, entry));
        assert!(entry > 0);
    }

    /// A long list is cut in a 32nd of its pairs, whole blocks, up to the longest
    /// segment; a short one in segments of SEGMENT.
    #[test]
    fn long_lists_have_longer_segments() {
        let length = |pairs: usize| {
            let list: Vec<Pair<()>> = (0..pairs as u32).map(|k| Pair::between(k, k + 1)).collect();
            Segments::new(pairs + 1, &list, true).len
        };
        assert_eq!(length(36_500), SEGMENT);
        // 200 000 / 32 = 6250 pairs: 25 blocks.
        assert_eq!(length(200_000), 25 * BLOCK);
        assert_eq!(length(1_000_000), MAX_SEGMENT);
    }

    /// A step not shared out is one segment that owns everything.
    #[test]
    fn an_unshared_list_is_one_segment_without_cross_entries() {
        let pairs = vec![
            Pair::between(0, 1),
            Pair::between(0, 7),
            Pair::between(3, 9),
        ];
        let s = Segments::new(10, &pairs, false);
        assert_eq!((s.count(), s.first.clone()), (1, vec![0, 10]));
        assert!(s.cross.is_empty() && s.slot.is_empty() && s.start == [0, 0]);
        let empty = Segments::new(10, &[] as &[Pair<()>], true);
        assert_eq!((empty.count(), empty.first.clone()), (1, vec![0, 10]));
    }
}
