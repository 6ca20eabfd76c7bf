//! Quasi-static equilibrium by Newton's method with a sparse direct solve
//! (`integrator.kind = "newton"`): the alternative to ADR ([`crate::adr`]) for a load step
//! whose cracks leave particles nearly cut free, where the relaxation's convergence
//! collapses with the softest mode.
//!
//! The static problem is `F(u) = f_int(u) + f_ext = 0` over the free dofs. Its Jacobian
//! `J = ∂F/∂u` is assembled by forward differences of the force pass itself, one
//! evaluation per colour and component: columns whose rows do not overlap share a
//! perturbation (distance-2 colouring of the two-bond pattern, as PETSc's `MatFDColoring`
//! and ColPack do). A particle's force depends on the displacements of the particles within
//! two bonds of it (its family and, through their dilatations, theirs), so that is the
//! pattern. The same code thus serves every force model (plain or position-aware LPS, any
//! influence function) without a hand-written tangent.
//!
//! `A = −(J + Jᵀ)/2` (symmetric positive definite for a stable solid; LPS derives from an
//! energy, so J is symmetric up to the finite differences) is factorised once per bond
//! state by faer's sparse Cholesky (the smaller fill of AMD and METIS nested dissection,
//! symbolic analysis once per pattern, sequential, so the numbers do not depend on the
//! thread count). The iteration
//! `u ← u + A⁻¹ F(u)` is Newton's method with A the tangent about the state the load step
//! starts from (the modified method once u moves on). Should it diverge or stall, or the
//! factorisation fail, even with larger diagonal shifts (about a
//! pre-stressed state the tangent can have the negative geometric stiffness of a
//! compressed particle's transverse modes), it goes on from its best state with A about
//! the reference state (u = 0, the small-strain stiffness, positive semi-definite), which
//! converges at the rate of the small geometric nonlinearity.
//!
//! A free dof whose particle has no intact bond is held where it is (its row and column
//! are decoupled): a piece cut out entirely has no static equilibrium.
//!
//! With a prescribed crack path ([`NewtonSolver::with_crack_band`]) the particles a
//! breakable bond can reach are eliminated last, and a new bond state that differs only
//! in the path's bonds refactorises only their dense block ([`band`]): the factor of the
//! rest stays the one of the last full factorisation, its linearisation point too.
//!
//! This module is pure numerics over a force callback; [`crate::wiring`] connects it to the
//! model.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

use crate::adr::free_norm;
use crate::bond_list::BondList;

mod band;
mod pattern;

pub use pattern::TwoBondPattern;

pub use band::BlockRestrictedForce;

/// The diagonal shift of the factorised matrix, relative to its mean diagonal: a mode
/// nothing holds (a rigid-body motion) then moves by its residual over this small
/// stiffness instead of by round-off over round-off, while the softest held mode of a
/// lattice (≈ (spacing / size)² of the mean diagonal, 1e-4 for 100 spacings) still
/// converges in a few modified-Newton updates.
const RIGID_SHIFT: f64 = 1e-8;

/// The force callback of [`NewtonSolver::solve`]: `F(u)` over every dof, or, while
/// restricted, at least at the dofs of the particles the restriction marks (the other
/// entries of `f` may hold anything). Any `FnMut(&[f64], &mut [f64])` is one that never
/// restricts.
pub trait ForcePass {
    /// `F(u)` into `f`.
    fn force(&mut self, u: &[f64], f: &mut [f64]);
    /// Restricts the following calls to the rows of the particles `rows` marks, or lifts
    /// the restriction (`None`).
    fn restrict(&mut self, rows: Option<&[bool]>) {
        let _ = rows;
    }
}

impl<F: FnMut(&[f64], &mut [f64])> ForcePass for F {
    fn force(&mut self, u: &[f64], f: &mut [f64]) {
        self(u, f)
    }
}

/// Settings of [`NewtonSolver::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// Most Newton updates.
    pub max_iterations: usize,
    /// Relative residual ‖F‖₂ / S over the free dofs at which to stop.
    pub tolerance: f64,
    /// The force scale S; `None`: ‖F(u⁰)‖₂ of the call's start.
    pub force_scale: Option<f64>,
}

/// Outcome of [`NewtonSolver::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonReport {
    /// Newton updates performed.
    pub iterations: usize,
    /// Relative residual at the returned `u`.
    pub residual: f64,
    /// Whether `residual ≤ tolerance`.
    pub converged: bool,
    /// Whether this call assembled and factorised a new Jacobian.
    pub factorised: bool,
}

/// The linear solve failed (faer's message as text).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("Newton's linear solve, {stage}: {message}")]
pub struct NewtonError {
    /// `"symbolic factorisation"` or `"numeric factorisation"`.
    pub stage: &'static str,
    /// faer's message.
    pub message: String,
}

/// The factorised Jacobian of one bond state and what builds it again; a cache (cloning a
/// model drops the factor, which the next solve rebuilds).
pub struct NewtonSolver {
    dim: usize,
    /// The finite-difference step's floor, m: 1e-6 of the shortest bond.
    step: f64,
    pattern: TwoBondPattern,
    colour: Vec<u32>,
    ncolours: u32,
    /// The fixed-dof mask the symbolic analysis is for.
    fixed: Vec<bool>,
    /// Lower-triangular CSC pattern over all dofs (fixed ones decoupled, unit diagonal).
    lower: Option<SymbolicSparseColMat<usize>>,
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    stack: MemBuffer,
    /// The bond state (intact masks) the factor is of.
    key: Option<(Vec<u8>, Vec<u8>)>,
    /// A prescribed crack path's band, eliminated last ([`band`]), if given.
    band: Option<band::CrackBand>,
    /// The band's dense data of the current factor (with `band`).
    band_factor: Option<band::BandFactor>,
    /// Full factorisations and band refactorisations so far.
    counts: (u64, u64),
    /// The last load step's solution, the first guess of the next solve of the same load
    /// step (see [`Self::warm_start`]).
    last_solution: Option<Solution>,
}

/// A load step's solution and what it was a solution of.
struct Solution {
    /// The load step's start and end times' bits.
    load_step: (u64, u64),
    fixed: Vec<bool>,
    masks: (Vec<u8>, Vec<u8>),
    u: Vec<f64>,
}

impl std::fmt::Debug for NewtonSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NewtonSolver")
            .field("dofs", &self.fixed.len())
            .field("colours", &self.ncolours)
            .field("nnz_l", &self.l_values.len())
            .field("factorised", &self.key.is_some())
            .finish()
    }
}

impl NewtonSolver {
    /// Pattern and colouring of `bonds` (every bond present) for `dim` components.
    pub fn new(bonds: &BondList, dim: usize) -> NewtonSolver {
        let pattern = TwoBondPattern::new(bonds);
        let (colour, ncolours) = pattern.colouring();
        let mut shortest = f64::INFINITY;
        for i in 0..bonds.num_particles() {
            bonds.for_each(i, |b| shortest = shortest.min(b.r0));
        }
        NewtonSolver {
            dim,
            step: if shortest.is_finite() {
                1e-6 * shortest
            } else {
                1e-9
            },
            pattern,
            colour,
            ncolours,
            fixed: Vec::new(),
            lower: None,
            symbolic: None,
            l_values: Vec::new(),
            stack: MemBuffer::new(StackReq::EMPTY),
            key: None,
            band: None,
            band_factor: None,
            counts: (0, 0),
            last_solution: None,
        }
    }

    /// Eliminates the band of the bonds `breakable` marks (a prescribed crack path, in
    /// the intact-mask layout) last, so that a bond state that differs only in those
    /// bonds refactorises only the band's block ([`band`]).
    pub fn with_crack_band(mut self, bonds: &BondList, breakable: (&[u8], &[u8])) -> Self {
        self.band = Some(band::CrackBand::new(bonds, breakable, self.dim));
        self.symbolic = None;
        self
    }

    /// Full factorisations and crack-band refactorisations so far.
    pub fn factorisations(&self) -> (u64, u64) {
        self.counts
    }

    /// The number of dofs in the crack band (0 without one).
    pub fn band_dofs(&self) -> usize {
        self.band.as_ref().map_or(0, |b| b.dofs.len())
    }

    /// Starts `u` (its free dofs) from the solution [`Self::remember`] kept if it was of
    /// the same load step: the same start and end times `load_step`, the same fixed dofs
    /// and bond state `key`. An implicit coupling solves each window's load step once per
    /// pass from the window's start, with loads that converge from pass to pass: from the
    /// last pass's solution, the residual is the change of the loads, and a pass needs
    /// fewer Newton updates. The first solve of a load step is untouched, so the warm start
    /// adds no dependence on earlier windows. Returns whether `u` was changed.
    pub fn warm_start(
        &self,
        load_step: (f64, f64),
        fixed: &[bool],
        key: (&[u8], &[u8]),
        u: &mut [f64],
    ) -> bool {
        let Some(last) = &self.last_solution else {
            return false;
        };
        let same = last.load_step == (load_step.0.to_bits(), load_step.1.to_bits())
            && last.fixed == fixed
            && last.masks.0 == key.0
            && last.masks.1 == key.1
            && last.u.len() == u.len();
        if same {
            for ((x, &guess), &held) in u.iter_mut().zip(&last.u).zip(fixed) {
                if !held {
                    *x = guess;
                }
            }
        }
        same
    }

    /// Keeps `u` as the solution of the load step from `load_step.0` to `load_step.1`
    /// (for [`Self::warm_start`]).
    pub fn remember(
        &mut self,
        load_step: (f64, f64),
        fixed: &[bool],
        key: (&[u8], &[u8]),
        u: &[f64],
    ) {
        self.last_solution = Some(Solution {
            load_step: (load_step.0.to_bits(), load_step.1.to_bits()),
            fixed: fixed.to_vec(),
            masks: (key.0.to_vec(), key.1.to_vec()),
            u: u.to_vec(),
        });
    }

    /// Colours of the distance-2 colouring (force passes per Jacobian: this × dim).
    pub fn colours(&self) -> u32 {
        self.ncolours
    }

    /// The lower CSC pattern over all dofs and its symbolic Cholesky, for `fixed`.
    fn analyse(&mut self, fixed: &[bool]) -> Result<(), NewtonError> {
        let dim = self.dim;
        let ndof = fixed.len();
        let mut col_ptr = Vec::with_capacity(ndof + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for c in 0..ndof {
            let j = c / dim;
            if fixed[c] {
                row_idx.push(c);
            } else {
                for &i in self.pattern.of(j) {
                    for e in 0..dim {
                        let r = i as usize * dim + e;
                        if r >= c && (r == c || !fixed[r]) {
                            row_idx.push(r);
                        }
                    }
                }
            }
            col_ptr.push(row_idx.len());
        }
        let err = |stage, e: &dyn std::fmt::Debug| NewtonError {
            stage,
            message: format!("{e:?}"),
        };
        let lower = SymbolicSparseColMat::new_checked(ndof, ndof, col_ptr, None, row_idx);
        self.band_factor = None;
        if let Some(band) = &self.band {
            // Nested dissection of the particles outside the band, then the band's, in
            // index order; supernodal, so the band's columns can be written back.
            let outside: Vec<bool> = band.in_band.iter().map(|&b| !b).collect();
            let particles = self
                .pattern
                .nested_dissection(Some(&outside))
                .unwrap_or_else(|| (0..band.in_band.len()).filter(|&i| outside[i]).collect());
            let perm: Vec<usize> = particles
                .iter()
                .flat_map(|&i| (0..dim).map(move |d| i * dim + d))
                .chain(band.dofs.iter().copied())
                .collect();
            let mut iperm = vec![0; ndof];
            for (k, &p) in perm.iter().enumerate() {
                iperm[p] = k;
            }
            let symbolic = factorize_symbolic_cholesky(
                lower.as_ref(),
                Side::Lower,
                SymmetricOrdering::Custom(PermRef::new_checked(&perm, &iperm, ndof)),
                CholeskySymbolicParams {
                    supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                    ..Default::default()
                },
            )
            .map_err(|e| err("symbolic factorisation", &e))?;
            return self.install(symbolic, lower, fixed);
        }
        // The smaller factor of AMD's and of METIS's nested dissection of the particles
        // (their dofs kept together), as CHOLMOD chooses.
        let amd = factorize_symbolic_cholesky(
            lower.as_ref(),
            Side::Lower,
            Default::default(),
            Default::default(),
        )
        .map_err(|e| err("symbolic factorisation", &e))?;
        let nd = self.pattern.nested_dissection(None).and_then(|particles| {
            let perm: Vec<usize> = particles
                .iter()
                .flat_map(|&i| (0..dim).map(move |d| i * dim + d))
                .collect();
            let mut iperm = vec![0; ndof];
            for (k, &p) in perm.iter().enumerate() {
                iperm[p] = k;
            }
            factorize_symbolic_cholesky(
                lower.as_ref(),
                Side::Lower,
                SymmetricOrdering::Custom(PermRef::new_checked(&perm, &iperm, ndof)),
                Default::default(),
            )
            .ok()
        });
        let symbolic = match nd {
            Some(nd) if nd.len_val() < amd.len_val() => nd,
            _ => amd,
        };
        self.install(symbolic, lower, fixed)
    }

    /// Keeps a symbolic analysis and the pattern it is of, for `fixed`.
    fn install(
        &mut self,
        symbolic: SymbolicCholesky<usize>,
        lower: SymbolicSparseColMat<usize>,
        fixed: &[bool],
    ) -> Result<(), NewtonError> {
        let err = |stage, e: &dyn std::fmt::Debug| NewtonError {
            stage,
            message: format!("{e:?}"),
        };
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        self.stack = MemBuffer::try_new(req).map_err(|e| err("symbolic factorisation", &e))?;
        self.l_values = vec![0.0; symbolic.len_val()];
        self.symbolic = Some(symbolic);
        self.lower = Some(lower);
        self.fixed = fixed.to_vec();
        self.key = None;
        Ok(())
    }

    /// `jac[(offset(j) + k) dim² + e dim + d] = ∂F_(i,e)/∂u_(j,d)`, i = `pattern.of(j)[k]`,
    /// by coloured forward differences of `force` at `u0`, for the free dofs of the
    /// particles that keep an intact bond (`has_bond`). With `only`: the columns of the
    /// particles it marks, correct in the rows of those particles only (the force passes
    /// are restricted to them).
    fn differences<F: ForcePass>(
        &self,
        u0: &[f64],
        has_bond: &[bool],
        force: &mut F,
        only: Option<&[bool]>,
    ) -> Vec<f64> {
        let dim = self.dim;
        let ndof = u0.len();
        let fixed = &self.fixed;
        // The step: 1e-6 of the shortest bond or of the largest displacement (the force
        // pass is linear in u up to the bond stretch's geometric term, of relative size
        // step/|ξ|; round-off stays near 1e-16 / 1e-6 of the differences).
        let eps = self
            .step
            .max(1e-6 * u0.iter().fold(0.0f64, |a, x| a.max(x.abs())));
        if only.is_some() {
            force.restrict(only);
        }
        let mut f0 = vec![0.0; ndof];
        force.force(u0, &mut f0);
        let mut jac = vec![0.0; self.pattern.neighbours.len() * dim * dim];
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); self.ncolours as usize];
        for (j, &c) in self.colour.iter().enumerate() {
            if only.is_none_or(|o| o[j]) {
                members[c as usize].push(j);
            }
        }
        let mut up = u0.to_vec();
        let mut fp = vec![0.0; ndof];
        let mut passes = 0usize;
        for colour in &members {
            for d in 0..dim {
                let perturbed: Vec<usize> = colour
                    .iter()
                    .copied()
                    .filter(|&j| !fixed[j * dim + d] && has_bond[j])
                    .collect();
                if perturbed.is_empty() {
                    continue;
                }
                for &j in &perturbed {
                    up[j * dim + d] += eps;
                }
                force.force(&up, &mut fp);
                passes += 1;
                for &j in &perturbed {
                    up[j * dim + d] = u0[j * dim + d];
                    let base = self.pattern.offsets[j];
                    for (k, &i) in self.pattern.of(j).iter().enumerate() {
                        for e in 0..dim {
                            let r = i as usize * dim + e;
                            jac[(base + k) * dim * dim + e * dim + d] = (fp[r] - f0[r]) / eps;
                        }
                    }
                }
            }
        }
        if only.is_some() {
            force.restrict(None);
        }
        tracing::debug!(passes, "Jacobian columns by coloured differences");
        jac
    }

    /// `∂F_r/∂u_c` from [`Self::differences`]' `jac` (c's particle's columns computed).
    fn jacobian_entry(&self, jac: &[f64], r: usize, c: usize) -> f64 {
        let dim = self.dim;
        let (i, e, j, d) = (r / dim, r % dim, c / dim, c % dim);
        let k = self.pattern.slot(j, i).expect("in the pattern");
        jac[(self.pattern.offsets[j] + k) * dim * dim + e * dim + d]
    }

    /// Assembles `A = −(J + Jᵀ)/2` at `u0` by coloured forward differences of `force` and
    /// factorises it. `has_bond[i]`: particle i keeps an intact bond. With a crack band,
    /// keeps the band's dense data for [`Self::refactorise_band`]; `about_reference` and
    /// `key` are what the factor is of.
    fn factorise<F: ForcePass>(
        &mut self,
        u0: &[f64],
        has_bond: &[bool],
        force: &mut F,
        about_reference: bool,
        key: (&[u8], &[u8]),
    ) -> Result<(), NewtonError> {
        let dim = self.dim;
        let ndof = u0.len();
        let assembly_started = std::time::Instant::now();
        let jac = self.differences(u0, has_bond, force, None);
        tracing::debug!(
            seconds = assembly_started.elapsed().as_secs_f64(),
            "Jacobian by coloured differences"
        );
        let fixed = &self.fixed;
        // Values of the lower pattern: fixed dofs and dofs of particles without an intact
        // bond decoupled with a diagonal of the mean diagonal's size.
        let entry = |r: usize, c: usize| self.jacobian_entry(&jac, r, c);
        let held = |dof: usize| fixed[dof] || !has_bond[dof / dim];
        let mut diag_sum = 0.0;
        let mut diag_count = 0usize;
        for c in 0..ndof {
            if !held(c) {
                diag_sum += -entry(c, c);
                diag_count += 1;
            }
        }
        let unit = if diag_count > 0 && diag_sum > 0.0 {
            diag_sum / diag_count as f64
        } else {
            1.0
        };
        let lower = self.lower.as_ref().expect("analysed");
        let (col_ptr, row_idx) = (lower.col_ptr(), lower.row_idx());
        let mut values = vec![0.0; row_idx.len()];
        for c in 0..ndof {
            for p in col_ptr[c]..col_ptr[c + 1] {
                let r = row_idx[p];
                values[p] = if held(c) || held(r) {
                    if r == c {
                        unit
                    } else {
                        0.0
                    }
                } else if r == c {
                    -entry(c, c)
                } else {
                    -0.5 * (entry(r, c) + entry(c, r))
                };
            }
        }
        // The diagonal positions, for the shift.
        let diagonal: Vec<usize> = (0..ndof)
            .filter(|&c| !held(c))
            .map(|c| col_ptr[c])
            .collect();
        let symbolic = self.symbolic.as_ref().expect("analysed");
        // A factorisation that meets a non-positive pivot (a crack has left a sliver with
        // a negative finite-difference curvature) is tried again with a larger shift: the
        // modified Newton iteration still converges to the true forces' equilibrium, more
        // slowly.
        let mut last_error = None;
        for shift in [RIGID_SHIFT, 1e-5, 1e-3] {
            let mut shifted = values.clone();
            for &p in &diagonal {
                shifted[p] += shift * unit;
            }
            let a = SparseColMatRef::new(lower.as_ref(), &shifted);
            match symbolic.factorize_numeric_llt::<f64>(
                &mut self.l_values,
                a,
                Side::Lower,
                LltRegularization {
                    dynamic_regularization_delta: unit,
                    dynamic_regularization_epsilon: 1e-9 * unit,
                },
                Par::Seq,
                MemStack::new(&mut self.stack),
                Default::default(),
            ) {
                Ok(_) => {
                    self.band_factor = match (&self.band, symbolic.raw()) {
                        (Some(band), SymbolicCholeskyRaw::Supernodal(supernodal)) => {
                            let nb = band.dofs.len();
                            let mut block = faer::Mat::<f64>::zeros(nb, nb);
                            for &c in &band.dofs {
                                let bc = band.band_index[c];
                                for p in col_ptr[c]..col_ptr[c + 1] {
                                    let br = band.band_index[row_idx[p]];
                                    if br != usize::MAX {
                                        block[(br, bc)] = shifted[p];
                                        block[(bc, br)] = shifted[p];
                                    }
                                }
                            }
                            Some(band::BandFactor::new(
                                supernodal,
                                &self.l_values,
                                block,
                                about_reference,
                                unit,
                                shift * unit,
                                (0..ndof).map(held).collect(),
                                (key.0.to_vec(), key.1.to_vec()),
                            ))
                        }
                        _ => None,
                    };
                    return Ok(());
                }
                Err(e) => last_error = Some(e),
            }
        }
        self.band_factor = None;
        Err(NewtonError {
            stage: "numeric factorisation",
            message: format!(
                "{:?} (the linearised stiffness is not positive definite even shifted by 1e-3 of its mean diagonal: an unstable or unconstrained solid)",
                last_error.expect("tried")
            ),
        })
    }

    /// Refactorises for the bond state `key` by updating only the crack band's block
    /// ([`band`]): the columns of the particles near the bonds that changed since the
    /// factor, by differences of `force` at `u0`, then the band's dense Cholesky.
    /// `false` (the factor unchanged or to be rebuilt) if the band does not hold the
    /// change, the factor is of the other linearisation point, or the block is not
    /// positive definite.
    fn refactorise_band<F: ForcePass>(
        &mut self,
        u0: &[f64],
        has_bond: &[bool],
        force: &mut F,
        about_reference: bool,
        key: (&[u8], &[u8]),
    ) -> bool {
        let dim = self.dim;
        let ndof = u0.len();
        let (Some(band), Some(factor)) = (self.band.as_mut(), self.band_factor.as_ref()) else {
            return false;
        };
        if factor.about_reference != about_reference {
            return false;
        }
        let old = (factor.masks.0.as_slice(), factor.masks.1.as_slice());
        let Some(mut near) = band.changed_near(old, key) else {
            return false;
        };
        let held: Vec<bool> = (0..ndof)
            .map(|d| self.fixed[d] || !has_bond[d / dim])
            .collect();
        for d in 0..ndof {
            if held[d] != factor.held[d] {
                if band.band_index[d] == usize::MAX {
                    return false;
                }
                near[d / dim] = true;
            }
        }
        let jac = self.differences(u0, has_bond, force, Some(&near));
        let band = self.band.as_ref().expect("a band");
        let mut factor = self.band_factor.take().expect("a band factor");
        let (unit, shift) = (factor.unit, factor.shift);
        for j in (0..near.len()).filter(|&j| near[j]) {
            for d in 0..dim {
                let c = j * dim + d;
                let bc = band.band_index[c];
                if held[c] {
                    for k in 0..band.dofs.len() {
                        factor.block[(k, bc)] = 0.0;
                        factor.block[(bc, k)] = 0.0;
                    }
                    factor.block[(bc, bc)] = unit;
                    continue;
                }
                for &i in self.pattern.of(j) {
                    let i = i as usize;
                    if !near[i] {
                        continue;
                    }
                    for e in 0..dim {
                        let r = i * dim + e;
                        if held[r] {
                            continue;
                        }
                        let br = band.band_index[r];
                        let v = if r == c {
                            shift - self.jacobian_entry(&jac, c, c)
                        } else {
                            -0.5 * (self.jacobian_entry(&jac, r, c)
                                + self.jacobian_entry(&jac, c, r))
                        };
                        factor.block[(br, bc)] = v;
                        factor.block[(bc, br)] = v;
                    }
                }
            }
        }
        factor.held = held;
        factor.masks = (key.0.to_vec(), key.1.to_vec());
        let Some(SymbolicCholeskyRaw::Supernodal(supernodal)) =
            self.symbolic.as_ref().map(|s| s.raw())
        else {
            return false;
        };
        if !factor.refactorise(supernodal, &mut self.l_values) {
            return false;
        }
        self.band_factor = Some(factor);
        true
    }

    /// Solves `F(u) = 0` from `u` (in/out) over the dofs not `fixed`. `key`: the bond
    /// state (the intact masks); a new one (or a new `fixed`) assembles and factorises the
    /// Jacobian again. `has_bond[i]`: particle i keeps an intact bond (else it is held).
    pub fn solve<F: ForcePass>(
        &mut self,
        u: &mut [f64],
        fixed: &[bool],
        has_bond: &[bool],
        key: (&[u8], &[u8]),
        settings: &NewtonSettings,
        mut force: F,
    ) -> Result<NewtonReport, NewtonError> {
        let ndof = u.len();
        assert!(
            fixed.len() == ndof && has_bond.len() * self.dim == ndof,
            "u and fixed need one entry per dof, has_bond one per particle"
        );
        assert_eq!(
            ndof,
            self.pattern.num_particles() * self.dim,
            "the pattern's dofs"
        );
        if self.symbolic.is_none() || self.fixed != fixed {
            self.analyse(fixed)?;
        }
        let dim = self.dim;
        let held = |dof: usize| fixed[dof] || !has_bond[dof / dim];
        let mut f = vec![0.0; ndof];
        force.force(u, &mut f);
        let f0 = free_norm(&f, fixed);
        let scale = settings.force_scale.unwrap_or(f0);
        let relative = |f: &[f64]| {
            let r = (0..ndof)
                .filter(|&d| !held(d))
                .map(|d| f[d] * f[d])
                .sum::<f64>()
                .sqrt();
            if scale > 0.0 {
                r / scale
            } else {
                r
            }
        };
        let mut residual = relative(&f);
        let mut factorised = false;
        let mut iterations = 0;
        // The factor is first the tangent about the current state (quadratic convergence
        // with the pre-stress's geometric stiffness). Should the iteration diverge or stall
        // with it (a compressed particle's transverse mode can have a negative geometric
        // stiffness there), it goes on from the last good state with the small-strain
        // stiffness about the reference state, positive semi-definite, which converges
        // at the rate of the geometric nonlinearity.
        let mut about_reference = false;
        let mut best = (residual, u.to_vec());
        let mut since_best = 0;
        while residual > settings.tolerance && iterations < settings.max_iterations {
            let current = self
                .key
                .as_ref()
                .is_some_and(|(a, b)| a.as_slice() == key.0 && b.as_slice() == key.1);
            if !current {
                self.key = None;
                let origin = if about_reference {
                    vec![0.0; ndof]
                } else {
                    u.to_vec()
                };
                let started = std::time::Instant::now();
                let outcome =
                    if self.refactorise_band(&origin, has_bond, &mut force, about_reference, key) {
                        tracing::debug!(
                            seconds = started.elapsed().as_secs_f64(),
                            band_dofs = self.band_dofs(),
                            "the crack band's block refactorised"
                        );
                        self.counts.1 += 1;
                        Ok(())
                    } else {
                        let outcome =
                            self.factorise(&origin, has_bond, &mut force, about_reference, key);
                        tracing::debug!(
                            seconds = started.elapsed().as_secs_f64(),
                            colours = self.ncolours,
                            nnz_l = self.l_values.len(),
                            "Jacobian assembled and factorised"
                        );
                        self.counts.0 += 1;
                        outcome
                    };
                if let Err(e) = outcome {
                    if about_reference {
                        return Err(e);
                    }
                    // The tangent is indefinite: the reference state's stiffness.
                    about_reference = true;
                    continue;
                }
                self.key = Some((key.0.to_vec(), key.1.to_vec()));
                factorised = true;
            }
            let mut rhs: Vec<f64> = (0..ndof)
                .map(|d| if held(d) { 0.0 } else { f[d] })
                .collect();
            let symbolic = self.symbolic.as_ref().expect("analysed");
            let llt = LltRef::<'_, usize, f64>::new(symbolic, &self.l_values);
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut rhs, ndof, 1),
                Par::Seq,
                MemStack::new(&mut self.stack),
            );
            for (d, du) in rhs.iter().enumerate() {
                if !held(d) {
                    u[d] += du;
                }
            }
            iterations += 1;
            force.force(u, &mut f);
            residual = relative(&f);
            if residual < best.0 {
                best = (residual, u.to_vec());
                since_best = 0;
            } else {
                since_best += 1;
            }
            let diverging = residual.is_nan() || residual >= 1e3 * best.0.max(settings.tolerance);
            if diverging || since_best >= 5 {
                // Back to the best state; with the reference stiffness, or stop.
                u.copy_from_slice(&best.1);
                force.force(u, &mut f);
                residual = best.0;
                if about_reference {
                    break;
                }
                about_reference = true;
                since_best = 0;
                self.key = None;
            }
        }
        tracing::debug!(iterations, residual, factorised, "Newton solve");
        Ok(NewtonReport {
            iterations,
            residual,
            converged: residual <= settings.tolerance,
            factorised,
        })
    }
}

#[cfg(test)]
mod tests;
