//! Inputs shared by the kernel tests.

/// Positions and displacements of a 13 × 9 (× 6 in 3D) unit lattice whose particles
/// with x index above 9 are jittered by 0.02 `rnd()` (so their bonds fill irregular
/// slots), with a displacement of 2e-3 `rnd()` per component; `rnd` is called in
/// raster order, jitter before displacement.
pub fn jittered_lattice(dim: usize, rnd: &mut impl FnMut() -> f64) -> (Vec<f64>, Vec<f64>) {
    let (nx, ny, nz) = (13usize, 9usize, if dim == 3 { 6 } else { 1 });
    let (mut x, mut u) = (Vec::new(), Vec::new());
    for iz in 0..nz {
        for iy in 0..ny {
            for ix in 0..nx {
                let jit = if ix > 9 { 0.02 } else { 0.0 };
                let p = [ix as f64 + jit * rnd(), iy as f64 + jit * rnd(), iz as f64];
                x.extend_from_slice(&p[..dim]);
                for _ in 0..dim {
                    u.push(2e-3 * rnd());
                }
            }
        }
    }
    (x, u)
}

/// Calls `$check::<D, MAXA, _, _>(w)` for the weight cases both kernel comparisons cover:
/// 2D and 3D, each influence function, with and without the LAMMPS partial volume, both
/// stretch rules (`MAXA`), on the unit lattice (δ = 3.015).
#[allow(unused_macros)] // a test crate that compares no weight cases on this target
macro_rules! each_weight_case {
    ($check:ident) => {{
        let (beta, gauss) = (
            Lammps::new(3.015, 1.0),
            Gauss {
                inv_d2: 1.0 / (3.015f64 * 3.015),
            },
        );
        $check::<2, false, _, _>(W { i: Inv, b: beta });
        $check::<3, false, _, _>(W { i: Inv, b: beta });
        $check::<3, true, _, _>(W { i: One, b: NoBeta });
        $check::<2, true, _, _>(W { i: gauss, b: beta });
        $check::<3, false, _, _>(W {
            i: gauss,
            b: NoBeta,
        });
    }};
}
