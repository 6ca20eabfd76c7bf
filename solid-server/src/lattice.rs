//! Particle generation: regular lattices (square 2D, simple cubic 3D; particles at cell
//! centres, `remove` boxes deleted, raster order) and particles at the cell centroids of
//! a mesh; and the locality (cell / Morton) order the model sorts mesh particles into
//! before building bonds (a lattice keeps its raster order, see `bond_list`).

use crate::config::{cell_count, LatticeConfig, RegionConfig};

/// Particles: flat positions (`dim` per particle), volumes and block ids.
#[derive(Debug, Clone)]
pub struct Particles {
    /// Spatial dimension.
    pub dim: usize,
    /// Reference positions, `dim` per particle, m.
    pub positions: Vec<f64>,
    /// Volumes, m^dim (per unit thickness in 2D: m^2).
    pub volumes: Vec<f64>,
    /// Mesh region of each particle (0 for a lattice).
    pub regions: Vec<u32>,
    /// Sites per axis (1 for the unused axes) when the particles are a full lattice in
    /// raster order, every site present: the bond search then uses the lattice's
    /// offsets. `None` otherwise.
    pub raster: Option<[usize; 3]>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.volumes.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.volumes.is_empty()
    }
}

/// Relative (to the spacing) widening of `remove` boxes against round-off.
const REMOVE_REL_TOL: f64 = 1.0e-9;

/// Lattice over a validated [`LatticeConfig`]: 2D (square) or 3D (simple cubic, `z`
/// given). Site `ix + nx (iy + ny iz)` at `x0 + (ix + ½)h` etc., volume `h^dim`; sites in
/// a `remove` box are dropped (the order of the rest is kept).
pub fn lattice(cfg: &LatticeConfig) -> Particles {
    let h = cfg.spacing;
    let nx = cell_count(cfg.x, h).max(1.0) as usize;
    let ny = cell_count(cfg.y, h).max(1.0) as usize;
    let (dim, nz, z0) = match cfg.z {
        Some(z) => (3, cell_count(z, h).max(1.0) as usize, z[0]),
        None => (2, 1, 0.0),
    };
    let tol = REMOVE_REL_TOL * h;
    let removed = |p: &[f64]| cfg.remove.iter().any(|r: &RegionConfig| r.contains(p, tol));
    let mut positions = Vec::with_capacity(dim * nx * ny * nz);
    let mut p = [0.0; 3];
    for iz in 0..nz {
        p[2] = z0 + (iz as f64 + 0.5) * h;
        for iy in 0..ny {
            p[1] = cfg.y[0] + (iy as f64 + 0.5) * h;
            for ix in 0..nx {
                p[0] = cfg.x[0] + (ix as f64 + 0.5) * h;
                if !removed(&p[..dim]) {
                    positions.extend_from_slice(&p[..dim]);
                }
            }
        }
    }
    let n = positions.len() / dim;
    Particles {
        dim,
        positions,
        volumes: vec![h.powi(dim as i32); n],
        regions: vec![0; n],
        raster: (n == nx * ny * nz).then_some([nx, ny, nz]),
    }
}

/// Square 2D lattice (kept for callers of the 2D-only API): [`lattice`] without `z`.
pub fn square_lattice(cfg: &LatticeConfig) -> Particles {
    lattice(cfg)
}

/// One particle per mesh cell: centroid, cell volume (area in 2D), cell region.
pub fn mesh_particles(m: &mesh::Mesh) -> Particles {
    let dim = m.dim;
    let n = m.num_cells();
    let mut positions = Vec::with_capacity(dim * n);
    let mut volumes = Vec::with_capacity(n);
    let mut regions = Vec::with_capacity(n);
    for c in 0..n {
        let x = m.cell_centroid(c);
        positions.extend_from_slice(&x[..dim]);
        volumes.push(m.cell_volume(c));
        regions.push(m.cell_region(c));
    }
    Particles {
        dim,
        positions,
        volumes,
        regions,
        raster: None,
    }
}

/// Spreads the low 21 bits of `v` to every third bit (3D Morton).
fn spread3(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x1f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// Spreads the low 32 bits of `v` to every second bit (2D Morton).
fn spread2(v: u64) -> u64 {
    let mut x = v & 0xffff_ffff;
    x = (x | (x << 16)) & 0x0000_ffff_0000_ffff;
    x = (x | (x << 8)) & 0x00ff_00ff_00ff_00ff;
    x = (x | (x << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
    x = (x | (x << 2)) & 0x3333_3333_3333_3333;
    x = (x | (x << 1)) & 0x5555_5555_5555_5555;
    x
}

/// Locality order: particles sorted by the Morton code of their cell (cubes of side
/// `cell`), ties (same cell) kept in input order. Returns `order` with new particle k =
/// old particle `order[k]`. Deterministic (a stable sort of integer keys).
pub fn locality_order(dim: usize, positions: &[f64], cell: f64) -> Vec<u32> {
    let n = positions.len() / dim;
    let mut lo = [f64::INFINITY; 3];
    for p in positions.chunks_exact(dim) {
        for k in 0..dim {
            lo[k] = lo[k].min(p[k]);
        }
    }
    let key = |p: &[f64]| -> u64 {
        let q = |k: usize| (((p[k] - lo[k]) / cell).floor().max(0.0)) as u64;
        if dim == 3 {
            spread3(q(0)) | (spread3(q(1)) << 1) | (spread3(q(2)) << 2)
        } else {
            spread2(q(0)) | (spread2(q(1)) << 1)
        }
    };
    let mut keyed: Vec<(u64, u32)> = positions
        .chunks_exact(dim)
        .enumerate()
        .map(|(i, p)| (key(p), i as u32))
        .collect();
    keyed.sort_unstable();
    debug_assert_eq!(keyed.len(), n);
    keyed.into_iter().map(|(_, i)| i).collect()
}

impl Particles {
    /// Reorders the particles: new particle k = old `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        let d = self.dim;
        let mut pos = Vec::with_capacity(self.positions.len());
        for &o in order {
            let o = o as usize;
            pos.extend_from_slice(&self.positions[o * d..(o + 1) * d]);
        }
        self.positions = pos;
        self.volumes = order.iter().map(|&o| self.volumes[o as usize]).collect();
        self.regions = order.iter().map(|&o| self.regions[o as usize]).collect();
        self.raster = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_counts_and_centres() {
        let p = square_lattice(&LatticeConfig {
            x: [0.0, 0.1],
            y: [0.0, 0.05],
            z: None,
            spacing: 1.0e-3,
            remove: Vec::new(),
        });
        assert_eq!(p.len(), 100 * 50);
        assert_eq!(p.dim, 2);
        assert!((p.positions[0] - 0.5e-3).abs() < 1e-15);
        assert!((p.positions[1] - 0.5e-3).abs() < 1e-15);
        let last = 2 * (p.len() - 1);
        assert!((p.positions[last] - 0.0995).abs() < 1e-12);
        assert!((p.positions[last + 1] - 0.0495).abs() < 1e-12);
        let total: f64 = p.volumes.iter().sum();
        assert!((total - 0.005).abs() < 1e-12);
    }

    #[test]
    fn cubic_lattice_with_lammps_notch_row() {
        // The LAMMPS plate, n = 8: n (n+1) nz − (n/4) nz sites.
        let (n, nz, a) = (8usize, 3usize, 1.0);
        let cfg = LatticeConfig {
            x: [-0.5 * a, (n as f64 - 0.5) * a],
            y: [-0.5 * a, (n as f64 + 0.5) * a],
            z: Some([-0.5 * a, (nz as f64 - 0.5) * a]),
            spacing: a,
            remove: vec![RegionConfig {
                x: [-0.5 * a, (n as f64 / 4.0 - 0.5) * a],
                y: [(n as f64 / 2.0 - 0.5) * a, (n as f64 / 2.0 + 0.5) * a],
                z: None,
                r: None,
            }],
        };
        let p = lattice(&cfg);
        assert_eq!(p.dim, 3);
        assert_eq!(p.len(), n * (n + 1) * nz - (n / 4) * nz);
        let order = locality_order(3, &p.positions, 3.0 * a);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert!(sorted.iter().enumerate().all(|(k, &o)| o as usize == k));
    }
}
