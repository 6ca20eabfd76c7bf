//! Particle generation: square lattice, particles at cell centres.

use crate::config::{cell_count, LatticeConfig};

/// Particles of a generated lattice: flat positions (`dim` per particle) and volumes.
#[derive(Debug, Clone)]
pub struct Particles {
    /// Spatial dimension.
    pub dim: usize,
    /// Reference positions, `dim` per particle, m.
    pub positions: Vec<f64>,
    /// Volumes, m^dim (per unit thickness in 2D: m^2).
    pub volumes: Vec<f64>,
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

/// Square 2D lattice over a validated [`LatticeConfig`]: `nx = round(Lx/h)` cells along x,
/// particle `ix + nx*iy` at `(x0 + (ix + ½)h, y0 + (iy + ½)h)`, volume `h²`.
pub fn square_lattice(cfg: &LatticeConfig) -> Particles {
    let h = cfg.spacing;
    let nx = cell_count(cfg.x, h).max(1.0) as usize;
    let ny = cell_count(cfg.y, h).max(1.0) as usize;
    let mut positions = Vec::with_capacity(2 * nx * ny);
    for iy in 0..ny {
        let y = cfg.y[0] + (iy as f64 + 0.5) * h;
        for ix in 0..nx {
            positions.push(cfg.x[0] + (ix as f64 + 0.5) * h);
            positions.push(y);
        }
    }
    Particles {
        dim: 2,
        positions,
        volumes: vec![h * h; nx * ny],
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
            spacing: 1.0e-3,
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
}
