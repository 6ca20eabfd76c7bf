//! The solid-server's hot loops, in a crate of their own so they are compiled once: the
//! cell-list neighbour search ([`neighbors`]), the blocked bond store the model runs on
//! ([`bond_list`]: blocks of [`bond_list::LANES`] particles, one bond per particle in each
//! slot) and the two passes of the linear peridynamic solid on it ([`kernel`]: dilatation
//! and per-particle coefficients, then force and bond breaking; 2D and 3D, every influence
//! function, optional LAMMPS partial volume, plain LPS or the position-aware correction;
//! portable loops, AVX2 and AVX-512 builds chosen at run time).
//!
//! Why a crate: the passes are generic over dimension, influence function and partial
//! volume, and their instances are most of the solid's machine code. In `solid-server`
//! they were compiled twice by `cargo test` (the library and its unit-test harness); here
//! they are compiled once, and this crate's tests (in `tests/`) link that build.
//!
//! What it must not do: know about configs, files, IPC or logging, or hold state across
//! calls. It takes slices and writes slices; `solid-server` builds them from its config
//! and owns parameters, caches and state. Every loop gathers per particle in a fixed
//! order, so results are bit-identical for any rayon thread count.

pub mod bond_list;
pub mod kernel;
pub mod neighbors;

/// Deterministic inputs for the tests of this crate and of `solid-server`.
pub mod testing {
    /// A linear congruential generator of uniform numbers in [0, 1) from `seed`: the same
    /// sequence on every machine, for random-looking but reproducible test points.
    pub fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }
}

pub use bond_list::BondList;
pub use neighbors::Bonds;
