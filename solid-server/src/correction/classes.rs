//! Classes of particles that share one computation of the correction's set-up.
//!
//! On a lattice most particles have the same family: the same bond vectors (up to the
//! rounding of x_j − x_i), lengths, neighbour volumes and material. Their corrected
//! weights and stiffness ratios are then the same numbers, so the set-up computes them
//! once per class, at the class's representative (its lowest-index particle), and gives
//! them to every member. A particle's class is fixed by a *signature*, a sequence of
//! words; particles are in one class when their signatures are equal word for word.
//! Signatures are hashed to find the candidates and compared in full, so a hash
//! collision never merges two classes.
//!
//! The result depends on the particles only, not on the thread count: classes are
//! numbered by their representatives' indices.

use rayon::prelude::*;

/// The class of every particle and the representative of every class.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Classes {
    /// Class of each particle.
    pub of: Vec<u32>,
    /// Representative (lowest-index member) of each class, ascending.
    pub reps: Vec<usize>,
}

/// FNV-style mixing of one word into a hash (enough to spread signatures into buckets;
/// equality is always checked on the full signature).
fn mix(h: u64, v: u64) -> u64 {
    (h ^ v).wrapping_mul(0x0000_0100_0000_01B3).rotate_left(31) ^ (v >> 17)
}

impl Classes {
    /// Classes of `n` particles; `signature(i, out)` pushes the words of particle `i`'s
    /// signature onto `out` (cleared before each call).
    pub fn build(n: usize, signature: impl Fn(usize, &mut Vec<u64>) + Sync) -> Classes {
        Self::build_hashed(n, signature, |words| {
            words.iter().fold(0xCBF2_9CE4_8422_2325, |h, &w| mix(h, w))
        })
    }

    /// [`Classes::build`] with the bucket hash `hash` of a signature.
    fn build_hashed(
        n: usize,
        signature: impl Fn(usize, &mut Vec<u64>) + Sync,
        hash: impl Fn(&[u64]) -> u64 + Sync,
    ) -> Classes {
        let sig = |i: usize, out: &mut Vec<u64>| {
            out.clear();
            signature(i, out);
        };
        let hashes: Vec<u64> = (0..n)
            .into_par_iter()
            .with_min_len(256)
            .map_init(Vec::new, |buf, i| {
                sig(i, buf);
                hash(buf)
            })
            .collect();
        // Particles by (hash, index): each run of one hash is a bucket of candidates.
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.par_sort_unstable_by_key(|&i| (hashes[i as usize], i));
        let mut starts = vec![0];
        starts
            .extend((1..n).filter(|&k| hashes[order[k] as usize] != hashes[order[k - 1] as usize]));
        starts.push(n);
        // Each bucket: its members' representatives, lowest index first.
        let rep_of: Vec<Vec<(u32, u32)>> = starts
            .par_windows(2)
            .map(|w| {
                let bucket = &order[w[0]..w[1]];
                if bucket.len() == 1 {
                    return vec![(bucket[0], bucket[0])];
                }
                // Most buckets hold one class: the members equal to the first are found
                // at once (in parallel for a large bucket), the rest one by one.
                let first = bucket[0];
                let mut first_sig = Vec::new();
                sig(first as usize, &mut first_sig);
                let same: Vec<bool> = bucket
                    .par_iter()
                    .with_min_len(1024)
                    .map_init(Vec::new, |buf, &i| {
                        sig(i as usize, buf);
                        *buf == first_sig
                    })
                    .collect();
                let mut reps: Vec<(u32, Vec<u64>)> = Vec::new();
                let mut out = Vec::with_capacity(bucket.len());
                let mut buf = Vec::new();
                for (&i, &is_first) in bucket.iter().zip(&same) {
                    if is_first {
                        out.push((i, first));
                        continue;
                    }
                    sig(i as usize, &mut buf);
                    match reps.iter().find(|(_, s)| *s == buf) {
                        Some((r, _)) => out.push((i, *r)),
                        None => {
                            reps.push((i, buf.clone()));
                            out.push((i, i));
                        }
                    }
                }
                out
            })
            .collect();
        let mut rep = vec![0u32; n];
        for (i, r) in rep_of.into_iter().flatten() {
            rep[i as usize] = r;
        }
        let reps: Vec<usize> = (0..n).filter(|&i| rep[i] as usize == i).collect();
        let mut id = vec![u32::MAX; n];
        for (c, &r) in reps.iter().enumerate() {
            id[r] = c as u32;
        }
        let of = rep.iter().map(|&r| id[r as usize]).collect();
        Classes { of, reps }
    }

    /// `per_class[class of i]` for every particle `i`.
    pub fn expand<T: Copy + Send + Sync>(&self, per_class: &[T]) -> Vec<T> {
        self.of.par_iter().map(|&c| per_class[c as usize]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// Signature of the tests: i % 7, and an extra word for every 5th particle.
    fn sig(i: usize, out: &mut Vec<u64>) {
        out.push((i % 7) as u64);
        if i.is_multiple_of(5) {
            out.push(99);
        }
    }

    fn expected(n: usize) -> Vec<usize> {
        let mut first = BTreeMap::new();
        for i in 0..n {
            first.entry((i % 7, i.is_multiple_of(5))).or_insert(i);
        }
        let mut reps: Vec<usize> = first.into_values().collect();
        reps.sort();
        reps
    }

    fn check(c: &Classes, n: usize) {
        assert_eq!(c.reps, expected(n));
        for i in 0..n {
            let r = c.reps[c.of[i] as usize];
            assert_eq!(
                (r % 7, r.is_multiple_of(5)),
                (i % 7, i.is_multiple_of(5)),
                "particle {i}"
            );
        }
    }

    #[test]
    fn equal_signatures_share_a_class_numbered_by_its_lowest_member_whatever_the_threads() {
        let c = Classes::build(1000, sig);
        assert_eq!(c.reps.len(), 14);
        check(&c, 1000);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| Classes::build(1000, sig));
        assert_eq!(one, c);
        let per_class: Vec<usize> = (0..c.reps.len()).collect();
        assert_eq!(c.expand(&per_class)[35], c.of[35] as usize);
    }

    #[test]
    fn a_hash_collision_does_not_merge_classes() {
        // Every signature hashed to one bucket, or to two that mix classes: the full
        // comparison still tells the classes apart.
        for hash in [|_: &[u64]| 7u64, |w: &[u64]| w.len() as u64] {
            let c = Classes::build_hashed(3000, sig, hash);
            check(&c, 3000);
        }
    }
}
