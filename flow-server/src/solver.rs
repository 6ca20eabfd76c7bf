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

use crate::ordering::{geometric_dissection, Graph};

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
    /// Symbolic analysis of the lower-triangular CSC pattern (`col_ptr`, sorted `row_idx`);
    /// `coords` (dimension, coordinates of each unknown) lets a large system be ordered by
    /// geometric nested dissection ([`crate::ordering`]).
    pub(crate) fn new(
        n: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        coords: Option<(usize, &[f64])>,
    ) -> Result<CholeskySolver, SolverError> {
        let err = |stage, e: &dyn std::fmt::Debug| SolverError {
            stage,
            message: format!("{e:?}"),
        };
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic = symbolic_cholesky_least_fill(&pattern, coords)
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

/// From this size on, with the unknowns' coordinates, the ordering is geometric nested
/// dissection alone ([`crate::ordering`]): METIS's multilevel dissection and AMD each
/// take seconds at 10^6 unknowns, and on the meshes of a flow model (quasi-uniform
/// cells) the coordinate cuts give about the same fill (the tests compare them).
const GEOMETRIC_DISSECTION_MIN_N: usize = 200_000;

/// Leaves of the geometric dissection: sets of at most this many unknowns are ordered by
/// METIS.
const GEOMETRIC_LEAF: usize = 256;

/// Symbolic Cholesky with a fill-reducing ordering: from [`GEOMETRIC_DISSECTION_MIN_N`]
/// unknowns with coordinates, geometric nested dissection; otherwise the one that gives
/// the smaller factor of faer's AMD and METIS nested dissection (much less fill on 3D
/// meshes), as CHOLMOD chooses. Every ordering is deterministic, so the choice is too.
fn symbolic_cholesky_least_fill(
    pattern: &SymbolicSparseColMat<usize>,
    coords: Option<(usize, &[f64])>,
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
    let custom = |perm: &[usize], iperm: &[usize]| {
        factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            SymmetricOrdering::Custom(PermRef::new_checked(perm, iperm, n)),
            Default::default(),
        )
    };
    if let Some((dim, x)) = coords.filter(|_| n >= GEOMETRIC_DISSECTION_MIN_N) {
        let graph = Graph::from_lower(n, pattern.col_ptr(), pattern.row_idx());
        let leaves = MetisLeaves::default();
        let leaf = |xadj: &[usize], adj: &[u32]| leaves.order(xadj, adj);
        let perm = geometric_dissection(&graph, dim, x, GEOMETRIC_LEAF, &leaf);
        let iperm = inverse_permutation(&perm).expect("a permutation");
        return custom(&perm, &iperm);
    }
    if n < NESTED_DISSECTION_MIN_N {
        return amd();
    }
    // Both orderings at once (the choice between them does not depend on the order).
    let (amd, nd_order) = rayon::join(amd, || nested_dissection(pattern));
    let amd = amd?;
    let Some((perm, iperm)) = nd_order else {
        return Ok(amd);
    };
    let nd = custom(&perm, &iperm)?;
    Ok(if nd.len_val() < amd.len_val() {
        nd
    } else {
        amd
    })
}

use metis_order::{node_nd, Idx};

/// The adjacency graph (CSR without the diagonal, METIS's `xadj`, `adjncy`) of a
/// lower-triangular pattern; `None` if it does not fit METIS's index type.
fn metis_graph(pattern: &SymbolicSparseColMat<usize>) -> Option<(Vec<Idx>, Vec<Idx>)> {
    let g = Graph::from_lower(pattern.nrows(), pattern.col_ptr(), pattern.row_idx());
    let xadj = g
        .xadj
        .iter()
        .map(|&x| Idx::try_from(x).ok())
        .collect::<Option<Vec<_>>>()?;
    let adjncy = g
        .adj
        .iter()
        .map(|&v| Idx::try_from(v).ok())
        .collect::<Option<Vec<_>>>()?;
    Some((xadj, adjncy))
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

/// The leaf ordering of the geometric dissection: METIS_NodeND of each leaf's induced
/// subgraph, computed once per distinct subgraph. On a structured mesh most leaves are
/// the same subgraph (the same box of the same grid, numbered alike), so a 10^6-node grid
/// needs a few dozen METIS calls instead of thousands. An ordering depends only on its
/// subgraph (METIS reseeds its random state at every call), so which leaf computes it
/// first does not matter.
#[derive(Default)]
struct MetisLeaves {
    known: std::sync::Mutex<std::collections::HashMap<Subgraph, Option<Vec<usize>>>>,
}

/// A leaf's induced subgraph (`xadj`, `adj`, local indices).
type Subgraph = (Vec<usize>, Vec<u32>);

impl MetisLeaves {
    fn order(&self, xadj: &[usize], adj: &[u32]) -> Option<Vec<usize>> {
        let lock = || self.known.lock().unwrap_or_else(|e| e.into_inner());
        let key = (xadj.to_vec(), adj.to_vec());
        if let Some(perm) = lock().get(&key) {
            return perm.clone();
        }
        let to_idx = |v: usize| Idx::try_from(v).ok();
        let perm = (|| {
            let x = xadj.iter().map(|&v| to_idx(v)).collect::<Option<_>>()?;
            let a = adj
                .iter()
                .map(|&v| to_idx(v as usize))
                .collect::<Option<_>>()?;
            node_nd(x, a)
        })();
        lock().insert(key, perm.clone());
        perm
    }
}

/// METIS nested-dissection ordering of the graph of a lower-triangular pattern:
/// `(perm, iperm)` with row `i` of the permuted matrix being row `perm[i]` of the original.
/// `None` if METIS fails (the caller then keeps AMD).
fn nested_dissection(pattern: &SymbolicSparseColMat<usize>) -> Option<(Vec<usize>, Vec<usize>)> {
    let (xadj, adjncy) = metis_graph(pattern)?;
    let perm = node_nd(xadj, adjncy)?;
    if perm.len() != pattern.nrows() {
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
        let mut s = CholeskySolver::new(3, vec![0, 2, 4, 5], vec![0, 1, 1, 2, 2], None).unwrap();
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

    /// The leaf cache changes nothing: the ordering is the one METIS on every leaf
    /// gives, and a structured grid needs few distinct leaves.
    #[test]
    fn cached_leaf_orderings_are_those_of_every_leaf() {
        let (n, col_ptr, row_idx, coords) = crate::ordering::tests::q4_grid(300);
        let graph = Graph::from_lower(n, &col_ptr, &row_idx);
        let every = |xadj: &[usize], adj: &[u32]| {
            node_nd(
                xadj.iter().map(|&v| v as Idx).collect(),
                adj.iter().map(|&v| v as Idx).collect(),
            )
        };
        let leaves = MetisLeaves::default();
        let cached = |xadj: &[usize], adj: &[u32]| leaves.order(xadj, adj);
        let a = geometric_dissection(&graph, 2, &coords, GEOMETRIC_LEAF, &every);
        let b = geometric_dissection(&graph, 2, &coords, GEOMETRIC_LEAF, &cached);
        assert_eq!(a, b);
        let distinct = leaves.known.lock().unwrap().len();
        assert!(distinct < 100, "{distinct} distinct leaves on a grid");
    }

    #[test]
    fn geometric_dissection_has_about_the_fill_of_metis_and_less_than_amd() {
        // A Q4 grid of 461² = 212 521 nodes (the geometric path), also with its nodes
        // moved off the lines (the coordinate cuts then follow no grid line).
        let (n, col_ptr, row_idx, coords) = crate::ordering::tests::q4_grid(460);
        assert!(n >= GEOMETRIC_DISSECTION_MIN_N);
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let mut state = 7u64;
        let mut jitter = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let moved: Vec<f64> = coords.iter().map(|c| c + 0.6 * jitter()).collect();
        let metis = {
            let (perm, iperm) = nested_dissection(&pattern).expect("METIS");
            factorize_symbolic_cholesky(
                pattern.as_ref(),
                Side::Lower,
                SymmetricOrdering::Custom(PermRef::new_checked(&perm, &iperm, n)),
                Default::default(),
            )
            .unwrap()
            .len_val()
        };
        let amd = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            Default::default(),
            Default::default(),
        )
        .unwrap()
        .len_val();
        for (x, name) in [(&coords, "grid"), (&moved, "moved nodes")] {
            let fill = symbolic_cholesky_least_fill(&pattern, Some((2, x)))
                .unwrap()
                .len_val();
            // The leaves' METIS calls run on several threads: the same fill on one.
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap()
                .install(|| symbolic_cholesky_least_fill(&pattern, Some((2, x))))
                .unwrap()
                .len_val();
            assert_eq!(
                fill, one,
                "{name}: the ordering depends on the thread count"
            );
            let ratio = fill as f64 / metis as f64;
            eprintln!("{name}: fill {fill}, METIS {metis} ({ratio:.3}), AMD {amd}");
            assert!(ratio < 1.05, "{name}: fill {fill} against METIS {metis}");
            assert!(fill < amd, "{name}: fill {fill} against AMD {amd}");
        }
    }
}
