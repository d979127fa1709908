//! The far ends of the pair list, fetched a block ahead of their evaluation.
//!
//! Along the Morton curve the `j` of most pairs lies within a few hundred particles of
//! its `i`, whose data the core holds from the pairs just before; but one pair in five
//! reaches further than [`FAR`] particles (20 % of the benchmark's pairs at N = 8000,
//! 27 000 and 64 000; 13 % beyond 1024: the curve's jumps across the octants' faces, and
//! the periodic images), and once the particles' arrays outgrow the caches (N ≈ 27 000
//! on the benchmark's host) those ends come from memory: the three lines of their
//! [`Body`](super::forces::Body). Their indices are known from the list, so while a
//! block of pairs is evaluated the records of the next block's far ends are asked for.
//! A prefetch has no architectural effect: the bits do not depend on it.
//!
//! Measured (BENCHMARKS.md, session 20, when the ends were seven arrays): +5 % at
//! N = 27 000 and +8 to +11 % at 64 000 on one thread; 10 instructions a particle-step
//! more at N = 8000 (0.5 %), 5 at 1000.

use super::forces::{Body, Kinematics, BLOCK};
use crate::neighbor::Pair;

/// How far along the list a pair's `j` must be from its `i` to be fetched ahead (256
/// and 1024 measured: 256 gave the larger gain at N = 64 000, and a prefetch of a line
/// the core holds costs an instruction).
const FAR: u32 = 256;

/// The ends of each block's pairs: how far its near ends reach, and its far ends.
#[derive(Clone, Debug, Default)]
pub(super) struct FarEnds {
    /// One past the last particle each block reads but its far ends.
    reach: Vec<u32>,
    /// The first entry of each block, then the number of entries.
    start: Vec<u32>,
    /// The `j` of each far pair, in pair order.
    j: Vec<u32>,
}

impl FarEnds {
    pub(super) fn new<H>(pairs: &[Pair<H>]) -> Self {
        let mut start = vec![0u32];
        let (mut reach, mut j) = (Vec::new(), Vec::new());
        for block in pairs.chunks(BLOCK) {
            let near = |p: &&Pair<H>| p.j - p.i <= FAR;
            let last = block.iter().filter(near).map(|p| p.j).max();
            reach.push(last.unwrap_or(0).max(block[block.len() - 1].i) + 1);
            j.extend(block.iter().filter(|p| !near(p)).map(|p| p.j));
            start.push(j.len() as u32);
        }
        Self { reach, start, j }
    }

    /// The far ends of block `b` (none if there is no such block).
    fn ends(&self, b: usize) -> &[u32] {
        match self.start.get(b..b + 2) {
            Some(range) => &self.j[range[0] as usize..range[1] as usize],
            None => &[],
        }
    }

    /// Ask for the records block `b` reads: those of its particles from `ahead` (the
    /// first not asked for yet, which moves on) to its reach, and its far ends'. The
    /// near ends lie up to [`FAR`] particles, 35 kB of records, ahead of the pairs'
    /// `i`: further than the hardware's own prefetch of the `i` stream runs, and the
    /// step's first pass has written every record since (8.7 MB at N = 64 000).
    pub(super) fn fetch(&self, b: usize, k: &Kinematics, ahead: &mut usize) {
        let Some(&reach) = self.reach.get(b) else {
            return;
        };
        let to = (reach as usize).min(k.body.len());
        if *ahead < to {
            touch_lines(&k.body[*ahead..to]);
            *ahead = to;
        }
        for &j in self.ends(b) {
            touch_lines(std::slice::from_ref(&k.body[j as usize]));
        }
    }
}

/// Ask for every cache line `records` lie on (a record of 136 bytes lies on three).
#[inline(always)]
fn touch_lines(records: &[Body]) {
    let first = records.as_ptr() as *const i8;
    let skip = first as usize % 64;
    let bytes = std::mem::size_of_val(records) + skip;
    for offset in (0..bytes).step_by(64) {
        touch(first.wrapping_sub(skip).wrapping_add(offset));
    }
}

/// Ask for the cache line at `address` into L2 (a hint; a no-op off x86-64).
#[inline(always)]
fn touch(address: *const i8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing architecturally and faults on no address; this
    // one is on a line of a record anyway.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T1};
        _mm_prefetch::<_MM_HINT_T1>(address);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = address;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each block lists exactly its pairs that reach further than FAR, in order, and
    /// how far its near pairs reach.
    #[test]
    fn each_block_lists_its_reach_and_far_ends_in_pair_order() {
        let pairs: Vec<Pair<()>> = (0..3 * BLOCK as u32 + 7)
            .map(|k| Pair::between(k, k + if k % 5 == 0 { FAR + 1 + k } else { FAR }))
            .collect();
        let far = FarEnds::new(&pairs);
        let blocks = pairs.chunks(BLOCK).count();
        assert!(far.ends(blocks).is_empty(), "no block beyond the list");
        for (b, block) in pairs.chunks(BLOCK).enumerate() {
            let listed = far.ends(b);
            let expected: Vec<u32> = block.iter().filter(|p| p.i % 5 == 0).map(|p| p.j).collect();
            assert_eq!(listed, expected.as_slice(), "block {b}");
            // The near pairs reach FAR beyond their i: the last one's j.
            let last_near = block.iter().filter(|p| p.i % 5 != 0).last().unwrap();
            assert_eq!(far.reach[b], last_near.j + 1, "block {b}");
        }
    }
}
