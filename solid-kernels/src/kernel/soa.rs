//! [`Soa`]: per-particle vector fields by component, the layout the block loops read.

use rayon::prelude::*;

/// A per-particle vector field by component (component c of particle i at `c·n + i`), the
/// layout the block kernels read: a slot's eight neighbours are then one contiguous load
/// per component.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Soa {
    dim: usize,
    n: usize,
    data: Vec<f64>,
}

impl Soa {
    /// The field `aos` (`dim` values per particle) by component.
    pub fn from_aos(dim: usize, aos: &[f64]) -> Soa {
        let mut s = Soa::default();
        s.assign(dim, aos);
        s
    }

    /// Overwrites with `aos` (`dim` values per particle), reusing the allocation.
    pub fn assign(&mut self, dim: usize, aos: &[f64]) {
        let n = aos.len() / dim;
        self.dim = dim;
        self.n = n;
        self.data.resize(dim * n, 0.0);
        if n == 0 {
            return;
        }
        self.data
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(c, comp)| {
                comp.par_iter_mut()
                    .with_min_len(4096)
                    .enumerate()
                    .for_each(|(i, v)| *v = aos[i * dim + c]);
            });
    }

    /// Number of particles.
    pub fn num_particles(&self) -> usize {
        self.n
    }

    /// Components per particle.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Panics (naming `who` and `what`) unless this is a field of `n` particles × `dim`.
    #[track_caller]
    pub fn check(&self, who: &str, what: &str, dim: usize, n: usize) {
        assert!(
            self.dim == dim && self.n == n,
            "{who}: {what} holds {} particles × {} components for {n} particles × {dim}",
            self.n,
            self.dim
        );
    }

    /// Component `c` of every particle.
    pub fn comp(&self, c: usize) -> &[f64] {
        &self.data[c * self.n..(c + 1) * self.n]
    }

    pub fn comps<const D: usize>(&self) -> [&[f64]; D] {
        assert_eq!(self.dim, D, "field dimension");
        std::array::from_fn(|c| self.comp(c))
    }
}
