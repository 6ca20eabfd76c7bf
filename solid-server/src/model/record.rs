//! The fields a record of the solid model holds ([`SolidModel::record_fields`]), and the
//! observables of the current state a partner can take: θ
//! ([`SolidModel::current_dilatation`]) and the crack opening
//! ([`SolidModel::crack_opening`]).

use super::SolidModel;
use crate::bond_list::LANES;
use crate::kernel::{dilatation_and_coefficients, Soa};
use proto::{Location, RecordField};
use rayon::prelude::*;

impl SolidModel {
    /// LPS dilatation θ_i = (d/m_i) Σ_intact V_j β ω r0 e of the current displacement and
    /// bonds, per particle (dimensionless): pass 1 of the kernels
    /// ([`dilatation_and_coefficients`]) run afresh, so unlike [`SolidModel::dilatation`]
    /// (the last force pass's cache) it is right after a restore, a `set_displacement` or
    /// the bonds a step broke. Allocates; the model is not changed.
    ///
    /// Without displacement every bond's elongation is exactly 0, so θ is 0 bit for bit
    /// and the pass is skipped (the set-up's initial outputs of a large body).
    pub fn current_dilatation(&self) -> Vec<f64> {
        if self.state.displacement.iter().all(|&u| u == 0.0) {
            return vec![0.0; self.num_particles()];
        }
        self.dilatation_pass()
    }

    /// θ by the kernels' pass 1, whatever the displacement.
    fn dilatation_pass(&self) -> Vec<f64> {
        let n = self.num_particles();
        let mut theta = vec![0.0; n];
        let mut coef = vec![[0.0; 2]; n];
        dilatation_and_coefficients(
            &self.ctx(),
            &self.bonds,
            &Soa::from_aos(self.params.dim, &self.state.displacement),
            &self.state.pore_pressure,
            None,
            &mut theta,
            &mut coef,
        );
        theta
    }

    /// The elongation |Y| − |ξ| of the bond from particle `i` to `j`, m.
    fn elongation(&self, i: usize, j: usize) -> f64 {
        let dim = self.params.dim;
        let (x, u) = (&self.params.positions, &self.state.displacement);
        let (mut xx, mut yy) = (0.0, 0.0);
        for c in 0..dim {
            let xi = x[j * dim + c] - x[i * dim + c];
            let y = xi + u[j * dim + c] - u[i * dim + c];
            xx += xi * xi;
            yy += y * y;
        }
        yy.sqrt() - xx.sqrt()
    }

    /// Volumetric strain per particle including the cracks: θ of the intact bonds (as
    /// [`SolidModel::current_dilatation`]) plus the broken bonds' share
    /// `(d/m_i) Σ_broken ω(|ξ|)|ξ| β(|ξ|) e_ij V_j`, with `e_ij = |Y| − |ξ|` the bond's
    /// elongation. The second sum is the nonlocal divergence of the displacement jump: a
    /// straight crack of opening w and length L adds w·L (w·A in 3D) to `Σ_i V_i ε_i`,
    /// half from each side, so the Biot source of the flow sees the volume a crack takes.
    /// Without a broken bond it is θ, bit for bit. Parallel over particles, the same bits
    /// for any thread count.
    pub fn volumetric_strain(&self) -> Vec<f64> {
        let mut eps = self.current_dilatation();
        let dim = self.params.dim as f64;
        let (v, m, wf) = (&self.params.volumes, &self.params.m, self.params.weight);
        eps.par_iter_mut()
            .with_min_len(256)
            .enumerate()
            .for_each(|(i, e)| {
                if self.bonds.lanes_with_broken_bonds(i / LANES) & (1 << (i % LANES)) == 0 {
                    return;
                }
                let mut s = 0.0;
                self.bonds.for_each(i, |b| {
                    if !b.intact {
                        s += v[b.j] * wf.wr0(b.r0) * self.elongation(i, b.j);
                    }
                });
                if m[i] > 0.0 {
                    *e += dim / m[i] * s;
                }
            });
        eps
    }

    /// Crack opening per particle, m: the largest elongation |Y| − |ξ| of the particle's
    /// broken bonds (0 without any, and never below 0). A bond that crosses a crack of
    /// aperture w normal to it stretches by w plus its small elastic part, an oblique one
    /// by less, so the largest is the aperture at the particle. Parallel over particles,
    /// the same bits for any thread count.
    pub fn crack_opening(&self) -> Vec<f64> {
        (0..self.num_particles())
            .into_par_iter()
            .with_min_len(256)
            .map(|i| {
                let mut w = 0.0f64;
                // Only particles with a broken bond have an opening (found from the
                // block's masks, without walking the intact bonds).
                let lane = i % LANES;
                if self.bonds.lanes_with_broken_bonds(i / LANES) & (1 << lane) == 0 {
                    return w;
                }
                self.bonds.for_each(i, |b| {
                    if !b.intact {
                        w = w.max(self.elongation(i, b.j));
                    }
                });
                w
            })
            .collect()
    }

    /// The model's current fields as record fields, per particle in the model's order
    /// ([`SolidModel::positions`]):
    ///
    /// - `displacement` \[m\], `dim` components;
    /// - `velocity` \[m/s\], `dim` components;
    /// - `damage` \[-\];
    /// - `dilatation` \[-\]: θ of the current configuration
    ///   ([`SolidModel::current_dilatation`]).
    pub fn record_fields(&self) -> Vec<RecordField> {
        let dim = self.params.dim as u32;
        vec![
            RecordField::vector(
                "displacement",
                "m",
                Location::Particles,
                dim,
                self.state.displacement.clone(),
            ),
            RecordField::vector(
                "velocity",
                "m/s",
                Location::Particles,
                dim,
                self.state.velocity.clone(),
            ),
            RecordField::scalar(
                "damage",
                "-",
                Location::Particles,
                self.state.damage.clone(),
            ),
            RecordField::scalar(
                "dilatation",
                "-",
                Location::Particles,
                self.current_dilatation(),
            ),
        ]
    }
}

#[cfg(test)]
mod tests {
    use crate::config::tests::example;
    use crate::config::{InitialConfig, NotchConfig, SolidConfig};
    use crate::test_support::model;
    use proto::{Location, RecordField};

    fn summary(f: &[RecordField]) -> Vec<(&str, &str, Location, u32, usize)> {
        f.iter()
            .map(|f| {
                (
                    f.name.as_str(),
                    f.unit.as_str(),
                    f.location,
                    f.components,
                    f.entities(),
                )
            })
            .collect()
    }

    /// A free `n`-site cube (or square with `dim = 2`) of spacing 1 mm, δ = 3.015 mm,
    /// ω = 1/r, pre-strained by `u = H (X − c)`.
    fn body(dim: usize, n: usize, h: &[[f64; 3]; 3], pv: &str) -> SolidConfig {
        let l = n as f64 * 1e-3;
        let (z, plane) = if dim == 3 {
            (format!("z = [0.0, {l:e}]"), "")
        } else {
            (String::new(), "plane = \"strain\"")
        };
        let mut cfg = SolidConfig::from_toml_str(&format!(
            r#"[lattice]
x = [0.0, {l:e}]
y = [0.0, {l:e}]
{z}
spacing = 1.0e-3
[material]
density = 2200.0
bulk_modulus = 12.0e9
shear_modulus = 9.0e9
critical_stretch = inf
[model]
{plane}
horizon = 3.015e-3
influence = "inverse_distance"
partial_volume = "{pv}"
correction = "none"
"#
        ))
        .expect("config");
        cfg.initial = Some(InitialConfig {
            displacement_gradient: (0..dim).map(|r| h[r][..dim].to_vec()).collect(),
            center: Some(vec![0.5 * l; dim]),
        });
        cfg
    }

    /// The skipped pass would give zeros too: undeformed, notched, under pore pressure,
    /// plain and position-aware.
    #[test]
    fn the_dilatation_without_displacement_is_the_kernels_zero() {
        use crate::config::Correction;
        for correction in [Correction::None, Correction::PositionAware] {
            let mut cfg = body(2, 16, &[[0.0; 3]; 3], "none");
            cfg.model.correction = correction;
            cfg.initial = None;
            cfg.notch = vec![NotchConfig {
                from: [3.0e-3, 8.0e-3],
                to: [12.0e-3, 8.0e-3],
            }];
            let mut m = model(&cfg).expect("model");
            let n = m.num_particles();
            m.set_pore_pressure(&vec![2.0e6; n]).unwrap();
            let pass = m.dilatation_pass();
            assert!(
                pass.iter().all(|t| t.to_bits() == 0),
                "{correction:?}: {pass:?}"
            );
            assert_eq!(m.current_dilatation(), pass);
        }
    }

    #[test]
    fn crack_opening_is_the_aperture_across_a_notch_and_zero_away_from_it() {
        // A 16 mm square cut along y = 8 mm (between two rows), its halves moved apart by
        // w: a vertical bond across the cut stretches by w exactly, an oblique one by less.
        let mut cfg = body(2, 16, &[[0.0; 3]; 3], "none");
        cfg.initial = None;
        cfg.notch = vec![NotchConfig {
            from: [0.0, 8.0e-3],
            to: [16.0e-3, 8.0e-3],
        }];
        let mut m = model(&cfg).expect("model");
        let w = 2.0e-6;
        let u: Vec<f64> = m
            .positions()
            .chunks(2)
            .flat_map(|p| [0.0, if p[1] > 8.0e-3 { w / 2.0 } else { -w / 2.0 }])
            .collect();
        m.set_displacement(&u).unwrap();
        let open = m.crack_opening();
        let mut at_cut = 0;
        for (p, o) in m.positions().chunks(2).zip(&open) {
            let from_cut = (p[1] - 8.0e-3).abs();
            if from_cut > 3.1e-3 {
                assert_eq!(*o, 0.0, "no broken bond at {p:?}");
            } else {
                // Rows within the horizon have a vertical bond across the cut.
                assert!((o - w).abs() < 1e-9 * w, "{o} at {p:?}");
                at_cut += 1;
            }
        }
        assert_eq!(at_cut, 6 * 16, "three rows on each side");
    }

    #[test]
    fn a_crack_adds_its_opening_times_its_length_to_the_volumetric_strain() {
        // The notched square of the crack-opening test, its halves moved apart by w: a
        // rigid motion of each half, so θ of the intact bonds is 0 to round-off, and
        // Σ V ε is the crack's area w · 16 mm.
        let mut cfg = body(2, 16, &[[0.0; 3]; 3], "none");
        cfg.initial = None;
        cfg.notch = vec![NotchConfig {
            from: [0.0, 8.0e-3],
            to: [16.0e-3, 8.0e-3],
        }];
        let mut m = model(&cfg).expect("model");
        let before = m.volumetric_strain();
        assert_eq!(before, m.current_dilatation(), "no opening yet: θ itself");
        let w = 2.0e-6;
        let u: Vec<f64> = m
            .positions()
            .chunks(2)
            .flat_map(|p| [0.0, if p[1] > 8.0e-3 { w / 2.0 } else { -w / 2.0 }])
            .collect();
        m.set_displacement(&u).unwrap();
        let theta = m.current_dilatation();
        let eps = m.volumetric_strain();
        let v = m.params.volumes.clone();
        let sum = |f: &[f64]| f.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
        assert!(sum(&theta).abs() < 1e-6 * w * 16.0e-3, "θ {}", sum(&theta));
        let area = w * 16.0e-3;
        // The edge particles have half families (m is theirs), so the sum is exact only
        // in the continuum limit: within 10 % on this 16 x 16 lattice.
        assert!(
            (sum(&eps) / area - 1.0).abs() < 0.1,
            "{} against {area}",
            sum(&eps)
        );
        // Away from the cut the two agree bit for bit.
        for (k, p) in m.positions().chunks(2).enumerate() {
            if (p[1] - 8.0e-3).abs() > 3.1e-3 {
                assert_eq!(eps[k], theta[k], "at {p:?}");
            }
        }
    }

    #[test]
    fn record_fields_have_names_units_and_lengths() {
        let mut m = model(&example()).expect("model");
        m.advance(0.0, 2.0e-6).expect("advance");
        let n = m.num_particles();
        let f = m.record_fields();
        assert_eq!(
            summary(&f),
            [
                ("displacement", "m", Location::Particles, 2, n),
                ("velocity", "m/s", Location::Particles, 2, n),
                ("damage", "-", Location::Particles, 1, n),
                ("dilatation", "-", Location::Particles, 1, n),
            ]
        );
        assert_eq!(f[0].values, m.displacement());
        assert_eq!(f[1].values, m.velocity());
        assert_eq!(f[2].values, m.damage());
        // The example is notched: some particle is damaged.
        assert!(f[2].values.iter().any(|&d| d > 0.0));
    }

    #[test]
    fn uniform_strain_gives_dilatation_equal_to_the_trace_in_the_interior() {
        #[rustfmt::skip]
        let h = [
            [3e-7, 1e-7, -2e-7],
            [0.5e-7, -1e-7, 0.7e-7],
            [-1e-7, 2e-7, 4e-7],
        ];
        for (dim, n) in [(2, 16), (3, 11)] {
            for pv in ["none", "lammps"] {
                let m = model(&body(dim, n, &h, pv)).expect("model");
                let f = m.record_fields();
                let theta = &f[3].values;
                assert_eq!(f[0].entities(), m.num_particles());
                assert_eq!(f[0].components as usize, dim);
                let tr: f64 = (0..dim).map(|k| h[k][k]).sum();
                let l = n as f64 * 1e-3;
                let mut checked = 0;
                for (i, (x, th)) in m.positions().chunks_exact(dim).zip(theta).enumerate() {
                    let depth = x.iter().map(|v| v.min(l - v)).fold(f64::INFINITY, f64::min);
                    if depth > 3.1e-3 {
                        // As the kernel tests: the linear part is exact; O(|H|²) and the
                        // f32 r0 in e's denominator stay below 1e-6 tr.
                        assert!(
                            (th - tr).abs() < 1e-6 * tr.abs(),
                            "{dim}D {pv} i {i}: θ {th} vs {tr}"
                        );
                        checked += 1;
                    }
                }
                assert!(checked >= 5usize.pow(dim as u32), "{dim}D: {checked}");
                // A surface site's θ is not tr H (the family is cut).
                assert!((theta[0] - tr).abs() > 1e-3 * tr.abs());
            }
        }
    }

    #[test]
    fn current_dilatation_is_right_where_the_cached_one_is_stale() {
        let h = [[1e-6, 0.0, 0.0], [0.0, 1e-6, 0.0], [0.0, 0.0, 0.0]];
        let mut m = model(&body(2, 12, &h, "none")).expect("model");
        // No force pass yet: the cache reads 0, the record θ of the pre-strain.
        assert!(m.dilatation().iter().all(|&t| t == 0.0));
        let fresh = m.current_dilatation();
        m.evaluate_forces();
        assert_eq!(fresh, m.dilatation(), "the same pass 1");
        // After a restore the cache is dropped; the record is unchanged.
        let bytes = m.snapshot();
        m.restore(&bytes).expect("restore");
        assert!(m.dilatation().iter().all(|&t| t == 0.0));
        assert_eq!(m.record_fields()[3].values, fresh);
    }

    #[test]
    fn the_water_in_a_crack_pushes_its_faces_apart_only_with_fluid_in_cracks() {
        // The 16 mm square cut along y = 8 mm, undeformed, every particle at the pore
        // pressure p. The force densities of the intact bonds are pairwise equal and
        // opposite, so the half above the cut feels no net force from them: the pressure
        // in the crack does not load its faces. With `fluid_in_cracks` the broken bonds
        // carry the fluid's −p, and the upper half is pushed up by about p × 16 mm (the
        // bonds across a line carry the stress −p I exactly on an unbounded lattice), for
        // plain and position-aware LPS alike.
        use crate::config::Correction;
        let p = 3.0e6;
        for correction in [Correction::None, Correction::PositionAware] {
            for fluid in [false, true] {
                let mut cfg = body(2, 16, &[[0.0; 3]; 3], "none");
                cfg.initial = None;
                cfg.model.correction = correction;
                cfg.model.fluid_in_cracks = fluid;
                cfg.notch = vec![NotchConfig {
                    from: [0.0, 8.0e-3],
                    to: [16.0e-3, 8.0e-3],
                }];
                let mut m = model(&cfg).expect("model");
                let n = m.num_particles();
                m.set_pore_pressure(&vec![p; n]).unwrap();
                m.evaluate_forces();
                let (x, v, f) = (m.positions(), m.volumes(), m.force_density());
                let up: f64 = (0..n)
                    .filter(|&i| x[2 * i + 1] > 8.0e-3)
                    .map(|i| f[2 * i + 1] * v[i])
                    .sum();
                let push = p * 16.0e-3;
                if fluid {
                    // Exact across the interior; the square's side faces (smaller m, so
                    // larger A) push the ends harder: 1.0498 p × 16 mm here.
                    assert!((up / push - 1.0).abs() < 0.1, "{correction:?}: {up} N/m");
                } else {
                    assert!(up.abs() < 1e-9 * push, "{correction:?}: {up} N/m");
                }
            }
        }
    }
}
