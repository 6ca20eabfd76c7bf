//! Boundary conditions: per-degree-of-freedom constraints built from the configured boxes.

use crate::config::{BoundaryConfig, BoundaryKind, ConfigError};

/// Constraint on one displacement component of one particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dof {
    /// Integrated.
    Free,
    /// Set every sub-step: u = value + rate·t (m), v = rate (m/s). `fixed` is (0, 0).
    Prescribed {
        /// u at t = 0, m.
        value: f64,
        /// du/dt, m/s.
        rate: f64,
    },
}

/// Builds the per-dof constraints (`dim` per particle). A particle is selected when its
/// reference position lies in the inclusive box, widened by `tol` (m) against round-off.
/// Boundaries apply in order; where sets overlap, the later entry wins per component.
/// A box that selects no particle is an error naming `boundary[i].region`.
pub fn build_constraints(
    dim: usize,
    positions: &[f64],
    boundaries: &[BoundaryConfig],
    tol: f64,
) -> Result<Vec<Dof>, ConfigError> {
    let mut dofs = vec![Dof::Free; positions.len()];
    for (bi, b) in boundaries.iter().enumerate() {
        let boxes = [b.region.x, b.region.y];
        let mut selected = 0usize;
        for (i, p) in positions.chunks_exact(dim).enumerate() {
            let inside = boxes
                .iter()
                .enumerate()
                .all(|(k, r)| p[k] >= r[0] - tol && p[k] <= r[1] + tol);
            if !inside {
                continue;
            }
            selected += 1;
            match b.kind {
                BoundaryKind::Fixed => {
                    for d in &mut dofs[i * dim..(i + 1) * dim] {
                        *d = Dof::Prescribed {
                            value: 0.0,
                            rate: 0.0,
                        };
                    }
                }
                BoundaryKind::Displacement => {
                    let c = b.component.ok_or_else(|| {
                        ConfigError::new(
                            format!("boundary[{bi}].component"),
                            "required with kind = \"displacement\"",
                        )
                    })?;
                    dofs[i * dim + c.index()] = Dof::Prescribed {
                        value: b.value.unwrap_or(0.0),
                        rate: b.rate.unwrap_or(0.0),
                    };
                }
            }
        }
        if selected == 0 {
            return Err(ConfigError::new(
                format!("boundary[{bi}].region"),
                format!("selects no particle (boundary `{}`)", b.name),
            ));
        }
    }
    Ok(dofs)
}

/// Sets the prescribed components at time `t` (s); returns true if any value of `u` or `v`
/// changed bitwise.
pub fn apply_prescribed(dofs: &[Dof], t: f64, u: &mut [f64], v: &mut [f64]) -> bool {
    let mut changed = false;
    for ((d, ui), vi) in dofs.iter().zip(u.iter_mut()).zip(v.iter_mut()) {
        if let Dof::Prescribed { value, rate } = *d {
            let un = value + rate * t;
            changed |= un.to_bits() != ui.to_bits() || rate.to_bits() != vi.to_bits();
            *ui = un;
            *vi = rate;
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Component, RegionConfig};

    #[test]
    fn boxes_select_and_later_entries_win() {
        let x = vec![0.5, 0.5, 1.5, 0.5, 2.5, 0.5];
        let bcs = vec![
            BoundaryConfig {
                name: "a".into(),
                region: RegionConfig {
                    x: [0.0, 1.5],
                    y: [0.0, 1.0],
                },
                kind: BoundaryKind::Fixed,
                component: None,
                value: None,
                rate: None,
            },
            BoundaryConfig {
                name: "b".into(),
                region: RegionConfig {
                    x: [1.5, 3.0],
                    y: [0.5, 0.5],
                },
                kind: BoundaryKind::Displacement,
                component: Some(Component::Y),
                value: Some(1.0),
                rate: Some(2.0),
            },
        ];
        let d = build_constraints(2, &x, &bcs, 1e-12).expect("ok");
        let fixed = Dof::Prescribed {
            value: 0.0,
            rate: 0.0,
        };
        let moving = Dof::Prescribed {
            value: 1.0,
            rate: 2.0,
        };
        assert_eq!(d, vec![fixed, fixed, fixed, moving, Dof::Free, moving]);
        let (mut u, mut v) = (vec![0.0; 6], vec![0.0; 6]);
        assert!(apply_prescribed(&d, 0.5, &mut u, &mut v));
        assert_eq!(u, vec![0.0, 0.0, 0.0, 2.0, 0.0, 2.0]);
        assert_eq!(v, vec![0.0, 0.0, 0.0, 2.0, 0.0, 2.0]);
        assert!(!apply_prescribed(&d, 0.5, &mut u, &mut v));

        let mut empty = bcs.clone();
        empty[1].region.y = [5.0, 6.0];
        let err = build_constraints(2, &x, &empty, 1e-12).expect_err("empty");
        assert_eq!(err.key, "boundary[1].region");
    }
}
