//! Sparse direct solvers: Cholesky (SPD pressure system) and LU (coupled Newton system).
//! Symbolic analysis once per pattern, numeric factorisation on demand, solves without
//! allocation. Sequential (`Par::Seq`) so results are bit-identical for any thread count.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

/// Failure of the linear solver, as text (faer's errors are not `Clone`/`PartialEq`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{stage}: {message}")]
pub struct SolverError {
    /// `"symbolic factorisation"`, `"numeric factorisation"` or `"solve"`.
    pub stage: &'static str,
    /// faer's message.
    pub message: String,
}

/// Cholesky solver for an SPD matrix with a fixed pattern (lower triangle, CSC).
pub(crate) struct CholeskySolver {
    pattern: SymbolicSparseColMat<usize>,
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    stack: MemBuffer,
    factored: bool,
}

impl std::fmt::Debug for CholeskySolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CholeskySolver")
            .field("n", &self.pattern.nrows())
            .field("nnz_l", &self.l_values.len())
            .field("factored", &self.factored)
            .finish()
    }
}

impl CholeskySolver {
    /// Symbolic analysis of the lower-triangular CSC pattern (`col_ptr`, sorted `row_idx`).
    pub(crate) fn new(
        n: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
    ) -> Result<CholeskySolver, SolverError> {
        let err = |stage, e: &dyn std::fmt::Debug| SolverError {
            stage,
            message: format!("{e:?}"),
        };
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic = symbolic_cholesky_least_fill(&pattern)
            .map_err(|e| err("symbolic factorisation", &e))?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let stack = MemBuffer::try_new(req).map_err(|e| err("symbolic factorisation", &e))?;
        let l_values = vec![0.0; symbolic.len_val()];
        Ok(CholeskySolver {
            pattern,
            symbolic,
            l_values,
            stack,
            factored: false,
        })
    }

    /// Numeric factorisation of the matrix with the analysed pattern and `values`.
    pub(crate) fn factorise(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.factored = false;
        let a = SparseColMatRef::new(self.pattern.as_ref(), values);
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.l_values,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.stack),
                Default::default(),
            )
            .map_err(|e| SolverError {
                stage: "numeric factorisation",
                message: format!("{e:?}"),
            })?;
        self.factored = true;
        Ok(())
    }

    /// Solves `A x = rhs` in place with the last factorisation.
    pub(crate) fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        if !self.factored {
            return Err(SolverError {
                stage: "solve",
                message: "no valid factorisation".into(),
            });
        }
        let n = rhs.len();
        let llt = LltRef::<'_, usize, f64>::new(&self.symbolic, &self.l_values);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut self.stack),
        );
        Ok(())
    }
}

/// Below this size AMD alone is used: nested dissection does not pay.
const NESTED_DISSECTION_MIN_N: usize = 20_000;

/// Symbolic Cholesky with the fill-reducing ordering that gives the smaller factor: faer's
/// AMD, or METIS nested dissection (much less fill on 3D meshes), as CHOLMOD chooses.
/// Both orderings are deterministic, so the choice is too.
fn symbolic_cholesky_least_fill(
    pattern: &SymbolicSparseColMat<usize>,
) -> Result<SymbolicCholesky<usize>, faer::sparse::FaerError> {
    let amd = || {
        factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            Default::default(),
            Default::default(),
        )
    };
    let n = pattern.nrows();
    if n < NESTED_DISSECTION_MIN_N {
        return amd();
    }
    // Both orderings at once (the choice between them does not depend on the order).
    let (amd, nd_order) = rayon::join(amd, || nested_dissection(pattern));
    let amd = amd?;
    let Some((perm, iperm)) = nd_order else {
        return Ok(amd);
    };
    let nd = factorize_symbolic_cholesky(
        pattern.as_ref(),
        Side::Lower,
        SymmetricOrdering::Custom(PermRef::new_checked(&perm, &iperm, n)),
        Default::default(),
    )?;
    Ok(if nd.len_val() < amd.len_val() {
        nd
    } else {
        amd
    })
}

/// From this size on, [`nested_dissection`] finds the top-level vertex separator first and
/// orders the two halves at once (two METIS calls on two threads; METIS keeps its state
/// per thread), which is what METIS's own recursion does next, so the ordering is as good.
const SPLIT_DISSECTION_MIN_N: usize = 200_000;

type Idx = metis_sys::idx_t;

/// The adjacency graph (CSR without the diagonal, METIS's `xadj`, `adjncy`) of a
/// lower-triangular pattern; `None` if it does not fit METIS's index type.
fn metis_graph(pattern: &SymbolicSparseColMat<usize>) -> Option<(Vec<Idx>, Vec<Idx>)> {
    let n = pattern.nrows();
    let col_ptr = pattern.col_ptr();
    let row_idx = pattern.row_idx();
    let mut degree = vec![0usize; n];
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                degree[i] += 1;
                degree[j] += 1;
            }
        }
    }
    let mut xadj = Vec::with_capacity(n + 1);
    xadj.push(0 as Idx);
    for d in &degree {
        let next = *xadj.last()? as usize + d;
        xadj.push(Idx::try_from(next).ok()?);
    }
    let mut fill: Vec<usize> = xadj[..n].iter().map(|x| *x as usize).collect();
    let mut adjncy = vec![0 as Idx; *xadj.last()? as usize];
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                adjncy[fill[i]] = j as Idx;
                fill[i] += 1;
                adjncy[fill[j]] = i as Idx;
                fill[j] += 1;
            }
        }
    }
    Some((xadj, adjncy))
}

/// METIS's default options.
fn default_options() -> [Idx; metis_sys::METIS_NOPTIONS as usize] {
    let mut options = [0 as Idx; metis_sys::METIS_NOPTIONS as usize];
    // SAFETY: `options` has the METIS_NOPTIONS entries METIS_SetDefaultOptions writes.
    unsafe { metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr()) };
    options
}

/// The inverse of a permutation of 0..n (`None` if `perm` is not one).
fn inverse_permutation(perm: &[usize]) -> Option<Vec<usize>> {
    let mut inv = vec![usize::MAX; perm.len()];
    for (i, &p) in perm.iter().enumerate() {
        if *inv.get(p)? != usize::MAX {
            return None;
        }
        inv[p] = i;
    }
    Some(inv)
}

/// METIS_NodeND of a graph: the vertices in elimination order (`perm`).
fn node_nd(mut xadj: Vec<Idx>, mut adjncy: Vec<Idx>) -> Option<Vec<usize>> {
    let n = xadj.len().checked_sub(1)?;
    if n == 0 {
        return Some(Vec::new());
    }
    // What the SAFETY comment below relies on.
    if adjncy.len() != xadj[n] as usize || adjncy.iter().any(|&v| v < 0 || v as usize >= n) {
        return None;
    }
    let mut nvtxs = Idx::try_from(n).ok()?;
    let mut options = default_options();
    let mut perm = vec![0 as Idx; n];
    let mut iperm = vec![0 as Idx; n];
    // SAFETY: every array has the length METIS_NodeND documents (n + 1, 2|E|, NOPTIONS,
    // n, n), and they live until the call returns; METIS keeps no pointer.
    let status = unsafe {
        metis_sys::METIS_NodeND(
            &mut nvtxs,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    (status == metis_sys::rstatus_et_METIS_OK).then(|| perm.iter().map(|p| *p as usize).collect())
}

/// METIS's vertex separator of a graph: per vertex 0 or 1 (its half) or 2 (separator).
fn vertex_separator(xadj: &mut [Idx], adjncy: &mut [Idx]) -> Option<Vec<Idx>> {
    let n = xadj.len().checked_sub(1)?;
    // What the SAFETY comment below relies on.
    if n == 0
        || adjncy.len() != xadj[n] as usize
        || adjncy.iter().any(|&v| v < 0 || v as usize >= n)
    {
        return None;
    }
    let mut nvtxs = Idx::try_from(n).ok()?;
    let mut options = default_options();
    let mut sepsize: Idx = 0;
    let mut part = vec![0 as Idx; n];
    // SAFETY: xadj has n + 1 entries, adjncy 2|E| (xadj[n]), options NOPTIONS and part
    // n, as METIS_ComputeVertexSeparator documents; all live until it returns.
    let status = unsafe {
        metis_sys::METIS_ComputeVertexSeparator(
            &mut nvtxs,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            &mut sepsize,
            part.as_mut_ptr(),
        )
    };
    (status == metis_sys::rstatus_et_METIS_OK).then_some(part)
}

/// The subgraph induced by the vertices with `part[v] == side`, and its vertices'
/// indices in the whole graph.
fn induced(
    xadj: &[Idx],
    adjncy: &[Idx],
    part: &[Idx],
    side: Idx,
) -> (Vec<Idx>, Vec<Idx>, Vec<usize>) {
    let vertices: Vec<usize> = (0..part.len()).filter(|&v| part[v] == side).collect();
    let mut local = vec![Idx::MAX; part.len()];
    for (k, &v) in vertices.iter().enumerate() {
        local[v] = k as Idx;
    }
    let mut sub_xadj = Vec::with_capacity(vertices.len() + 1);
    let mut sub_adj = Vec::new();
    sub_xadj.push(0);
    for &v in &vertices {
        for &w in &adjncy[xadj[v] as usize..xadj[v + 1] as usize] {
            if part[w as usize] == side {
                sub_adj.push(local[w as usize]);
            }
        }
        sub_xadj.push(sub_adj.len() as Idx);
    }
    (sub_xadj, sub_adj, vertices)
}

/// METIS nested-dissection ordering of the graph of a lower-triangular pattern:
/// `(perm, iperm)` with row `i` of the permuted matrix being row `perm[i]` of the original.
/// `None` if METIS fails (the caller then keeps AMD). From [`SPLIT_DISSECTION_MIN_N`]
/// unknowns on: the top-level separator, then both halves at once, the separator last.
fn nested_dissection(pattern: &SymbolicSparseColMat<usize>) -> Option<(Vec<usize>, Vec<usize>)> {
    let n = pattern.nrows();
    let (mut xadj, mut adjncy) = metis_graph(pattern)?;
    let perm = if n < SPLIT_DISSECTION_MIN_N {
        node_nd(xadj, adjncy)?
    } else {
        let part = vertex_separator(&mut xadj, &mut adjncy)?;
        let (xa, aa, va) = induced(&xadj, &adjncy, &part, 0);
        let (xb, ab, vb) = induced(&xadj, &adjncy, &part, 1);
        drop((xadj, adjncy));
        let (pa, pb) = rayon::join(|| node_nd(xa, aa), || node_nd(xb, ab));
        let mut perm: Vec<usize> = pa?.into_iter().map(|k| va[k]).collect();
        perm.extend(pb?.into_iter().map(|k| vb[k]));
        perm.extend((0..n).filter(|&v| part[v] == 2));
        perm
    };
    if perm.len() != n {
        return None;
    }
    let iperm = inverse_permutation(&perm)?;
    Some((perm, iperm))
}

/// LU solver for a general square matrix with a fixed pattern (full CSC, sorted rows).
pub(crate) struct LuSolver {
    pattern: SymbolicSparseColMat<usize>,
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
    stack: MemBuffer,
    factored: bool,
}

impl std::fmt::Debug for LuSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LuSolver")
            .field("n", &self.pattern.nrows())
            .field("factored", &self.factored)
            .finish()
    }
}

impl LuSolver {
    /// Symbolic analysis (fill-reducing ordering) of the pattern, done once.
    pub(crate) fn new(
        n: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
    ) -> Result<LuSolver, SolverError> {
        let err = |e: &dyn std::fmt::Debug| SolverError {
            stage: "symbolic factorisation",
            message: format!("{e:?}"),
        };
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic =
            factorize_symbolic_lu(pattern.as_ref(), Default::default()).map_err(|e| err(&e))?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let stack = MemBuffer::try_new(req).map_err(|e| err(&e))?;
        Ok(LuSolver {
            pattern,
            symbolic,
            numeric: NumericLu::new(),
            stack,
            factored: false,
        })
    }

    /// Numeric factorisation (partial pivoting) with the analysed pattern and `values`.
    pub(crate) fn factorise(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.factored = false;
        let a = SparseColMatRef::new(self.pattern.as_ref(), values);
        self.symbolic
            .factorize_numeric_lu::<f64>(
                &mut self.numeric,
                a,
                Par::Seq,
                MemStack::new(&mut self.stack),
                Default::default(),
            )
            .map_err(|e| SolverError {
                stage: "numeric factorisation",
                message: format!("{e:?}"),
            })?;
        self.factored = true;
        Ok(())
    }

    /// Solves `A x = rhs` in place with the last factorisation.
    pub(crate) fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        if !self.factored {
            return Err(SolverError {
                stage: "solve",
                message: "no valid factorisation".into(),
            });
        }
        let n = rhs.len();
        LuRef::<'_, usize, f64>::new_unchecked(&self.symbolic, &self.numeric)
            .solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(rhs, n, 1),
                Par::Seq,
                MemStack::new(&mut self.stack),
            );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_spd_system_and_rejects_an_indefinite_one() {
        // [4 1 0; 1 3 1; 0 1 2], lower triangle.
        let mut s = CholeskySolver::new(3, vec![0, 2, 4, 5], vec![0, 1, 1, 2, 2]).unwrap();
        s.factorise(&[4.0, 1.0, 3.0, 1.0, 2.0]).unwrap();
        let x = [1.0, -2.0, 0.5];
        let mut b = [
            4.0 * x[0] + x[1],
            x[0] + 3.0 * x[1] + x[2],
            x[1] + 2.0 * x[2],
        ];
        s.solve_in_place(&mut b).unwrap();
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14);
        }
        let e = s.factorise(&[-4.0, 1.0, 3.0, 1.0, 2.0]).unwrap_err();
        assert_eq!(e.stage, "numeric factorisation");
        assert!(s.solve_in_place(&mut b).is_err());
    }

    #[test]
    fn lu_solves_a_small_nonsymmetric_system() {
        // [4 1 0; 2 3 1; 0 -1 2], full CSC.
        let mut s = LuSolver::new(3, vec![0, 2, 5, 7], vec![0, 1, 0, 1, 2, 1, 2]).unwrap();
        s.factorise(&[4.0, 2.0, 1.0, 3.0, -1.0, 1.0, 2.0]).unwrap();
        let x = [1.0, -2.0, 0.5];
        let mut b = [
            4.0 * x[0] + x[1],
            2.0 * x[0] + 3.0 * x[1] + x[2],
            -x[1] + 2.0 * x[2],
        ];
        s.solve_in_place(&mut b).unwrap();
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14);
        }
    }

    /// The lower-triangular pattern (diagonal included) of the 5-point Laplacian on an
    /// m × m grid.
    fn grid_pattern(m: usize) -> SymbolicSparseColMat<usize> {
        let n = m * m;
        let (mut col_ptr, mut rows) = (vec![0usize], Vec::new());
        for j in 0..n {
            rows.push(j);
            if j % m + 1 < m {
                rows.push(j + 1);
            }
            if j + m < n {
                rows.push(j + m);
            }
            col_ptr.push(rows.len());
        }
        SymbolicSparseColMat::new_checked(n, n, col_ptr, None, rows)
    }

    #[test]
    fn split_nested_dissection_is_a_permutation_with_the_fill_of_metis_alone() {
        // 460 × 460 = 211 600 unknowns: the split path (separator, then both halves).
        let pattern = grid_pattern(460);
        let n = pattern.nrows();
        assert!(n >= SPLIT_DISSECTION_MIN_N);
        let (perm, iperm) = nested_dissection(&pattern).expect("METIS");
        let mut seen = vec![false; n];
        for (i, &p) in perm.iter().enumerate() {
            assert!(!seen[p] && iperm[p] == i);
            seen[p] = true;
        }
        let fill = |perm: &[usize], iperm: &[usize]| {
            factorize_symbolic_cholesky(
                pattern.as_ref(),
                Side::Lower,
                SymmetricOrdering::Custom(PermRef::new_checked(perm, iperm, n)),
                Default::default(),
            )
            .unwrap()
            .len_val()
        };
        let split = fill(&perm, &iperm);
        // METIS's own recursion on the whole graph.
        let (xadj, adjncy) = metis_graph(&pattern).unwrap();
        let whole = node_nd(xadj, adjncy).unwrap();
        let whole_inv = inverse_permutation(&whole).unwrap();
        let alone = fill(&whole, &whole_inv);
        let ratio = split as f64 / alone as f64;
        assert!(
            ratio < 1.05,
            "split fill {split} against {alone} ({ratio:.3})"
        );
        // And far below AMD's on a 2D grid.
        let amd = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            Default::default(),
            Default::default(),
        )
        .unwrap()
        .len_val();
        assert!(split < amd, "split {split}, AMD {amd}");
    }
}
