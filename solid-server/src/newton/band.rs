//! The crack band of a prescribed crack path (`[[crack_path]]`): the particles whose rows
//! of the Jacobian a broken bond can change, eliminated last, so that a new bond state
//! refactorises only the band's dense block instead of the whole matrix.
//!
//! Breaking the bond a–b changes the stiffness only among the family of a (its
//! dilatation's support, a included) and among that of b: the bond's own term and the
//! dilatation's squared term couple no one else (the weighted volumes and correction
//! weights are frozen). With every breakable bond's ends known, the **band** is those ends
//! and their families. Ordered last, the factor is `L = [[L_A, 0], [L_BA, L_C]]` with
//! `L_C L_Cᵀ = C − L_BA L_BAᵀ`, where only C, the band's block, ever changes. A new bond
//! state then costs finite differences of the columns of the particles near the newly
//! broken bonds and one dense Cholesky of the band's block, written into the sparse
//! factor's last supernodes, where a full factorisation costs every colour's force pass
//! and the whole sparse factor. (Schur-complement updates of this kind are the usual
//! way to refactor a local change; here the locality comes from the prescribed path.)
//!
//! The band's dofs are the factor's last rows and columns; [`BandFactor`] keeps the rest
//! of the matrix's share of their Schur complement and the band's current block, dense.

use faer::linalg::cholesky::llt::factor::{cholesky_in_place, LltRegularization};
use faer::linalg::matmul::matmul;
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::{Accum, Mat, Par};

use crate::bond_list::BondList;

/// The band of a crack path over a bond list (see the module docs).
#[derive(Debug)]
pub(super) struct CrackBand {
    /// Per particle: an end of a bond the path may break.
    pub(super) endpoint: Vec<bool>,
    /// Per particle: in the band (an end or in an end's family).
    pub(super) in_band: Vec<bool>,
    /// Per dof: its index among the band's dofs (in dof order), or `usize::MAX`.
    pub(super) band_index: Vec<usize>,
    /// The band's dofs in dof order.
    pub(super) dofs: Vec<usize>,
    /// A copy of the bonds, for listing the bonds that differ between two masks.
    scratch: BondList,
}

impl CrackBand {
    /// The band of `bonds` for the breakable bonds marked in `breakable` (the intact-mask
    /// layout), `dim` dofs per particle.
    pub(super) fn new(bonds: &BondList, breakable: (&[u8], &[u8]), dim: usize) -> CrackBand {
        let n = bonds.num_particles();
        let mut scratch = bonds.clone();
        let present = bonds.present_masks();
        let and = |a: &[u8], b: &[u8]| a.iter().zip(b).map(|(x, y)| x & y).collect::<Vec<u8>>();
        scratch.set_intact_masks(&and(breakable.0, present.0), &and(breakable.1, present.1));
        let mut endpoint = vec![false; n];
        for i in 0..n {
            scratch.for_each(i, |b| {
                if b.intact {
                    endpoint[i] = true;
                    endpoint[b.j] = true;
                }
            });
        }
        let mut in_band = endpoint.clone();
        for (i, &end) in endpoint.iter().enumerate() {
            if end {
                bonds.for_each(i, |b| in_band[b.j] = true);
            }
        }
        let mut band_index = vec![usize::MAX; n * dim];
        let mut dofs = Vec::new();
        for (i, _) in in_band.iter().enumerate().filter(|(_, &b)| b) {
            for d in 0..dim {
                band_index[i * dim + d] = dofs.len();
                dofs.push(i * dim + d);
            }
        }
        CrackBand {
            endpoint,
            in_band,
            band_index,
            dofs,
            scratch,
        }
    }

    /// The particles near the bonds whose state differs between `a` and `b` (their ends
    /// and the ends' families), or `None` if one of those bonds is not breakable (the
    /// band does not hold the change).
    pub(super) fn changed_near(
        &mut self,
        a: (&[u8], &[u8]),
        b: (&[u8], &[u8]),
    ) -> Option<Vec<bool>> {
        let xor = |x: &[u8], y: &[u8]| x.iter().zip(y).map(|(p, q)| p ^ q).collect::<Vec<u8>>();
        self.scratch
            .set_intact_masks(&xor(a.0, b.0), &xor(a.1, b.1));
        let n = self.endpoint.len();
        let mut ends = vec![false; n];
        let mut outside = false;
        for (i, end) in ends.iter_mut().enumerate() {
            self.scratch.for_each(i, |bond| {
                if bond.intact {
                    *end = true;
                    outside |= !self.endpoint[i] || !self.endpoint[bond.j];
                }
            });
        }
        if outside {
            return None;
        }
        let mut near = ends.clone();
        for (i, &end) in ends.iter().enumerate() {
            if end {
                self.scratch.for_each(i, |bond| near[bond.j] = true);
            }
        }
        Some(near)
    }
}

/// The dense data of a factor whose last rows are the band's (see the module docs).
#[derive(Debug)]
pub(super) struct BandFactor {
    /// `−L_BA L_BAᵀ`: the rest of the matrix's share of the band's Schur complement.
    rest: Mat<f64>,
    /// The band's block of the factorised matrix as it is now (shift included).
    pub(super) block: Mat<f64>,
    /// Whether the factor is about the reference state (see `NewtonSolver::solve`).
    pub(super) about_reference: bool,
    /// The decoupled diagonal's value and the shift added to the free diagonal.
    pub(super) unit: f64,
    pub(super) shift: f64,
    /// Per dof, whether it was held (decoupled) in the factorised matrix.
    pub(super) held: Vec<bool>,
    /// The bond state (intact masks) the factor is of.
    pub(super) masks: (Vec<u8>, Vec<u8>),
}

/// Calls `f(row, column, value index)` for every stored entry of the factor's lower
/// triangle in the columns from `first` on (rows ≥ columns), in the permuted numbering.
fn for_each_trailing_entry(
    symbolic: &SymbolicSupernodalCholesky<usize>,
    first: usize,
    mut f: impl FnMut(usize, usize, usize),
) {
    let supernodes = symbolic
        .supernode_begin()
        .iter()
        .zip(symbolic.supernode_end())
        .zip(symbolic.col_ptr_for_val());
    for (s, ((&start, &end), &base)) in supernodes.enumerate() {
        if end <= first {
            continue;
        }
        let pattern = symbolic.supernode(s).pattern();
        let nrows = (end - start) + pattern.len();
        for c in start.max(first)..end {
            let column = base + (c - start) * nrows;
            for r in c..end {
                f(r, c, column + (r - start));
            }
            for (k, &r) in pattern.iter().enumerate() {
                f(r, c, column + (end - start) + k);
            }
        }
    }
}

impl BandFactor {
    /// The band's data of a full factor `l_values` of `block` (the band's block of the
    /// factorised matrix, in band numbering, shift included): `rest = L_C L_Cᵀ − block`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        symbolic: &SymbolicSupernodalCholesky<usize>,
        l_values: &[f64],
        block: Mat<f64>,
        about_reference: bool,
        unit: f64,
        shift: f64,
        held: Vec<bool>,
        masks: (Vec<u8>, Vec<u8>),
    ) -> BandFactor {
        let nb = block.nrows();
        let first = symbolic.nrows() - nb;
        let mut lc = Mat::<f64>::zeros(nb, nb);
        for_each_trailing_entry(symbolic, first, |r, c, k| {
            lc[(r - first, c - first)] = l_values[k];
        });
        let mut rest = Mat::<f64>::zeros(nb, nb);
        matmul(
            rest.as_mut(),
            Accum::Replace,
            lc.as_ref(),
            lc.as_ref().transpose(),
            1.0,
            Par::Seq,
        );
        for c in 0..nb {
            for r in 0..nb {
                rest[(r, c)] -= block[(r, c)];
            }
        }
        BandFactor {
            rest,
            block,
            about_reference,
            unit,
            shift,
            held,
            masks,
        }
    }

    /// Factorises `rest + block` (dense) and writes it into the factor's band columns;
    /// `false` (nothing written) if it is not positive definite.
    pub(super) fn refactorise(
        &self,
        symbolic: &SymbolicSupernodalCholesky<usize>,
        l_values: &mut [f64],
    ) -> bool {
        let nb = self.block.nrows();
        let mut s = Mat::<f64>::zeros(nb, nb);
        for c in 0..nb {
            for r in c..nb {
                s[(r, c)] = self.rest[(r, c)] + self.block[(r, c)];
            }
        }
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            nb,
            Par::Seq,
            Default::default(),
        );
        let mut mem = faer::dyn_stack::MemBuffer::new(req);
        let ok = cholesky_in_place(
            s.as_mut(),
            LltRegularization::default(),
            Par::Seq,
            faer::dyn_stack::MemStack::new(&mut mem),
            Default::default(),
        )
        .is_ok();
        if ok {
            let first = symbolic.nrows() - nb;
            for_each_trailing_entry(symbolic, first, |r, c, k| {
                l_values[k] = s[(r - first, c - first)];
            });
        }
        ok
    }
}

/// A [`super::ForcePass`] over the kernels' block passes: restricted to some particles'
/// rows, `pass` gets the blocks whose dilatation those rows read (the particles' and
/// their families') and the blocks of the rows themselves, so that a column's finite
/// difference near a crack costs a few blocks instead of the whole body.
pub struct BlockRestrictedForce<'a, P> {
    /// `pass(u, f, Some((dilatation blocks, force blocks)))`, or `None`: every block.
    pass: P,
    bonds: &'a BondList,
    /// Whether restricting is allowed (not with loads that read every row, plates).
    restrictable: bool,
    blocks: Option<(Vec<bool>, Vec<bool>)>,
}

impl<'a, P> BlockRestrictedForce<'a, P> {
    /// `pass` over the blocks of `bonds`; `restrictable`: see the field.
    pub fn new(pass: P, bonds: &'a BondList, restrictable: bool) -> Self {
        BlockRestrictedForce {
            pass,
            bonds,
            restrictable,
            blocks: None,
        }
    }
}

impl<P: FnMut(&[f64], &mut [f64], Option<(&[bool], &[bool])>)> super::ForcePass
    for BlockRestrictedForce<'_, P>
{
    fn force(&mut self, u: &[f64], f: &mut [f64]) {
        let only = self
            .blocks
            .as_ref()
            .map(|(d, r)| (d.as_slice(), r.as_slice()));
        (self.pass)(u, f, only)
    }

    fn restrict(&mut self, rows: Option<&[bool]>) {
        use crate::bond_list::LANES;
        self.blocks = match rows {
            Some(rows) if self.restrictable => {
                let nb = self.bonds.num_blocks();
                let (mut dil, mut own) = (vec![false; nb], vec![false; nb]);
                for (i, _) in rows.iter().enumerate().filter(|(_, &r)| r) {
                    own[i / LANES] = true;
                    dil[i / LANES] = true;
                    self.bonds.for_each(i, |b| dil[b.j / LANES] = true);
                }
                Some((dil, own))
            }
            _ => None,
        };
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::NewtonSolver;
    use super::*;

    #[test]
    fn the_band_holds_the_ends_of_breakable_bonds_and_their_families() {
        // A 10 x 10 lattice, bonds to the 8 nearest, the path: bonds crossing y = 4.5.
        let side = 10;
        let positions: Vec<f64> = (0..side * side)
            .flat_map(|p| [(p % side) as f64, (p / side) as f64])
            .collect();
        let bonds = crate::bond_list::build_bond_list(2, &positions, 1.5, &|_, _| true);
        let mut path = bonds.clone();
        let crossing =
            |i: usize, j: usize| (positions[2 * i + 1] - 4.5) * (positions[2 * j + 1] - 4.5) < 0.0;
        let mut ids = Vec::new();
        for i in 0..side * side {
            bonds.for_each(i, |b| {
                if !crossing(i, b.j) {
                    ids.push(b.id);
                }
            });
        }
        for id in ids {
            path.break_bond(id);
        }
        let band = CrackBand::new(&bonds, path.intact_masks(), 2);
        for p in 0..side * side {
            let y = positions[2 * p + 1];
            assert_eq!(band.endpoint[p], y == 4.0 || y == 5.0, "particle {p}");
            assert_eq!(band.in_band[p], (3.0..=6.0).contains(&y), "particle {p}");
        }
        assert_eq!(band.dofs.len(), 2 * 4 * side);
    }

    /// Springs along the intact bonds of `bonds` plus an energy of each particle's linear
    /// dilatation over its intact bonds (forces two bonds apart, as LPS's), a load on the
    /// right column `side − 1`.
    pub(in crate::newton) fn two_bond_force<'a>(
        positions: &'a [f64],
        bonds: &'a BondList,
        side: usize,
    ) -> impl Fn(&[f64], &mut [f64]) + 'a {
        move |u: &[f64], f: &mut [f64]| {
            f.iter_mut().for_each(|x| *x = 0.0);
            for i in 0..bonds.num_particles() {
                let mut family = Vec::new();
                bonds.for_each(i, |b| {
                    if b.intact {
                        let (dx, dy) = (
                            positions[2 * b.j] - positions[2 * i],
                            positions[2 * b.j + 1] - positions[2 * i + 1],
                        );
                        let r = dx.hypot(dy);
                        family.push((b.j, [dx / r, dy / r]));
                    }
                });
                let mut theta = 0.0;
                for &(j, nij) in &family {
                    let ext =
                        (u[2 * j] - u[2 * i]) * nij[0] + (u[2 * j + 1] - u[2 * i + 1]) * nij[1];
                    theta += ext;
                    for c in 0..2 {
                        f[2 * i + c] += 5.0 * ext * nij[c];
                        f[2 * j + c] -= 5.0 * ext * nij[c];
                    }
                }
                for &(j, nij) in &family {
                    for c in 0..2 {
                        f[2 * j + c] -= 3.0 * theta * nij[c];
                        f[2 * i + c] += 3.0 * theta * nij[c];
                    }
                }
                if i % side == side - 1 {
                    f[2 * i] += 1.0;
                    f[2 * i + 1] += 0.3;
                }
            }
        }
    }

    #[test]
    fn a_crack_band_refactorisation_solves_what_a_full_one_solves() {
        // A 12 x 12 lattice held on its left column, the crack path: the bonds crossing
        // y = 5.5. Solved intact, then with the path's bonds at x < 5 broken in two steps:
        // the band's solver refactorises only the band (one full factorisation in all),
        // needs the updates a solver without a band needs, and matches its solution.
        let side = 12;
        let n = side * side;
        let positions: Vec<f64> = (0..n)
            .flat_map(|p| [(p % side) as f64, (p / side) as f64])
            .collect();
        let crossing =
            |i: usize, j: usize| (positions[2 * i + 1] - 5.5) * (positions[2 * j + 1] - 5.5) < 0.0;
        let mut bonds = crate::bond_list::build_bond_list(2, &positions, 1.5, &|_, _| true);
        let mut path = bonds.clone();
        let mut off_path = Vec::new();
        for i in 0..n {
            path.for_each(i, |b| {
                if !crossing(i, b.j) {
                    off_path.push(b.id);
                }
            });
        }
        off_path.into_iter().for_each(|id| path.break_bond(id));
        let mut banded = NewtonSolver::new(&bonds, 2).with_crack_band(&bonds, path.intact_masks());
        assert_eq!(banded.band_dofs(), 2 * 4 * side, "rows y = 4 to 7");
        let mut plain = NewtonSolver::new(&bonds, 2);
        let fixed: Vec<bool> = (0..2 * n).map(|d| (d / 2) % side == 0).collect();
        let settings = crate::newton::NewtonSettings {
            max_iterations: 10,
            tolerance: 1e-12,
            force_scale: None,
        };
        for reach in [0.0, 2.5, 4.5] {
            let mut ids = Vec::new();
            for i in 0..n {
                bonds.for_each(i, |b| {
                    if b.intact && crossing(i, b.j) && positions[2 * i] < reach {
                        ids.push(b.id);
                    }
                });
            }
            ids.into_iter().for_each(|id| bonds.break_bond(id));
            let has_bond: Vec<bool> = (0..n)
                .map(|i| {
                    let mut any = false;
                    bonds.for_each(i, |b| any |= b.intact);
                    any
                })
                .collect();
            let force = two_bond_force(&positions, &bonds, side);
            let solve = |solver: &mut NewtonSolver| {
                let mut u = vec![0.0; 2 * n];
                let report = solver
                    .solve(
                        &mut u,
                        &fixed,
                        &has_bond,
                        bonds.intact_masks(),
                        &settings,
                        &force,
                    )
                    .unwrap();
                assert!(report.converged && report.factorised, "{report:?}");
                (u, report.iterations)
            };
            let ((a, banded_updates), (b, plain_updates)) = (solve(&mut banded), solve(&mut plain));
            // (Each update leaves the factor's diagonal shift of 1e-8 times the residual.)
            assert!(plain_updates <= 3, "reach {reach}: {plain_updates}");
            assert_eq!(banded_updates, plain_updates, "reach {reach}");
            let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for d in 0..2 * n {
                assert!(
                    (a[d] - b[d]).abs() < 1e-10 * scale,
                    "reach {reach}, dof {d}: {} against {}",
                    a[d],
                    b[d]
                );
            }
        }
        assert_eq!(banded.factorisations(), (1, 2));
        assert_eq!(plain.factorisations(), (3, 0));
    }
}
