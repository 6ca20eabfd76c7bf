//! METIS nested-dissection orderings (`METIS_NodeND`) for the sparse Cholesky and LU
//! factorisations of both servers: the flow's pressure and Newton systems, the solid's
//! Newton load steps. The one home of the METIS call, so that its lock is one lock.
//!
//! The vendored METIS keeps its random-number state in a global that it reseeds at every
//! call: two calls at once on two threads change each other's orderings, and a
//! factorisation's rounding with them. [`node_nd`] therefore makes one call at a time in
//! the process, and its ordering depends only on its graph.
//!
//! This crate only orders graphs: it knows nothing of meshes, particles or matrices, and
//! it must not keep state between calls.

/// METIS's index type.
pub type Idx = metis_sys::idx_t;

/// One METIS call at a time in this process (crate docs).
static METIS_CALL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `METIS_NodeND` with METIS's default options of the graph `xadj`, `adjncy` (CSR
/// without self-loops, each edge in both directions): the vertices in elimination order.
/// `None` if the arrays are not a graph of `xadj.len() − 1` vertices, or if METIS fails.
pub fn node_nd(mut xadj: Vec<Idx>, mut adjncy: Vec<Idx>) -> Option<Vec<usize>> {
    let n = xadj.len().checked_sub(1)?;
    if n == 0 {
        return Some(Vec::new());
    }
    // What the SAFETY comment below relies on.
    let edges = usize::try_from(xadj[n]).ok()?;
    if adjncy.len() != edges
        || xadj[0] != 0
        || xadj.windows(2).any(|w| w[1] < w[0])
        || adjncy.iter().any(|&v| v < 0 || v as usize >= n)
    {
        return None;
    }
    let mut nvtxs = Idx::try_from(n).ok()?;
    let mut options = [0 as Idx; metis_sys::METIS_NOPTIONS as usize];
    let mut perm = vec![0 as Idx; n];
    let mut iperm = vec![0 as Idx; n];
    let _one_at_a_time = METIS_CALL.lock().unwrap_or_else(|e| e.into_inner());
    // SAFETY: `options` has the METIS_NOPTIONS entries METIS_SetDefaultOptions writes;
    // `xadj` (n + 1, non-decreasing from 0), `adjncy` (xadj[n] entries, each in 0..n),
    // `perm` and `iperm` (n) have the lengths METIS_NodeND documents, checked above, and
    // outlive the call; METIS keeps no pointer.
    let status = unsafe {
        metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr());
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
    (status == metis_sys::rstatus_et_METIS_OK).then(|| perm.iter().map(|&p| p as usize).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_is_ordered_as_a_permutation_and_a_bad_graph_is_refused() {
        // The path 0 - 1 - 2 - 3 - 4.
        let xadj = vec![0, 1, 3, 5, 7, 8];
        let adjncy = vec![1, 0, 2, 1, 3, 2, 4, 3];
        let perm = node_nd(xadj.clone(), adjncy.clone()).expect("orders");
        let mut sorted = perm.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, vec![0, 1, 2, 3, 4]);
        assert_eq!(
            node_nd(xadj.clone(), adjncy.clone()),
            Some(perm),
            "the same again"
        );
        assert_eq!(node_nd(vec![0], vec![]), Some(vec![]));
        assert_eq!(node_nd(vec![], vec![]), None);
        assert_eq!(
            node_nd(vec![0, 1, 2], vec![1, 5]),
            None,
            "a vertex out of range"
        );
        assert_eq!(
            node_nd(vec![0, 2, 1, 2], vec![1, 2]),
            None,
            "xadj decreasing"
        );
        assert_eq!(node_nd(xadj, vec![1, 0]), None, "too few edges");
    }
}
