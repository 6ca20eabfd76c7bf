//! Facet topology: matching boundary facets to cell facets ([`Mesh::new`]'s boundary check)
//! and the facet → cell map the Gmsh import uses to orient boundary facets outward.

use std::collections::{HashMap, HashSet};

use crate::{Mesh, MeshError};

/// Sorted facet node key (unused entries `u32::MAX`).
pub(crate) fn facet_key(f: &[u32]) -> [u32; 4] {
    let mut k = [u32::MAX; 4];
    k[..f.len()].copy_from_slice(f);
    k.sort_unstable();
    k
}

impl Mesh {
    /// Checks unique boundary names, facet array lengths and node indices, and that every
    /// boundary facet is a cell facet (see [`Mesh::new`]).
    pub(crate) fn check_boundaries(&self) -> Result<(), MeshError> {
        self.check_boundaries_counted().map(|_| ())
    }

    /// [`Mesh::check_boundaries`], returning how many cell facets it keyed and looked up:
    /// only those whose nodes are all boundary nodes, O(boundary) rather than O(cells) for
    /// the meshes we generate. The count is what the tests check instead of a timing.
    fn check_boundaries_counted(&self) -> Result<usize, MeshError> {
        let num_nodes = self.num_nodes();
        let npf = self.kind.nodes_per_facet();
        let mut names = HashSet::new();
        let mut on_boundary = vec![false; num_nodes];
        let mut wanted = HashSet::new();
        for b in &self.boundaries {
            if !names.insert(b.name.as_str()) {
                return Err(MeshError::DuplicateBoundary {
                    name: b.name.clone(),
                });
            }
            if !b.facets.len().is_multiple_of(npf) {
                return Err(MeshError::Length {
                    array: "boundary facets",
                    len: b.facets.len(),
                    stride: npf,
                });
            }
            for (facet, f) in b.facets.chunks_exact(npf).enumerate() {
                if let Some(&node) = f.iter().find(|&&n| n as usize >= num_nodes) {
                    return Err(MeshError::FacetNodeOutOfRange {
                        name: b.name.clone(),
                        facet,
                        node,
                        num_nodes,
                    });
                }
                for &n in f {
                    on_boundary[n as usize] = true;
                }
                wanted.insert(facet_key(f));
            }
        }
        if wanted.is_empty() {
            return Ok(0);
        }
        // Only cell facets whose nodes are all boundary nodes can match: cheap filter so
        // large generated meshes do not hash every cell facet.
        let mut found = HashSet::new();
        let mut keyed = 0;
        for c in 0..self.num_cells() {
            let nodes = self.cell_nodes(c);
            for lf in self.kind.local_facets() {
                if lf.iter().all(|&i| on_boundary[nodes[i] as usize]) {
                    let mut f = [0u32; 4];
                    for (k, &i) in lf.iter().enumerate() {
                        f[k] = nodes[i];
                    }
                    let key = facet_key(&f[..npf]);
                    keyed += 1;
                    if wanted.contains(&key) {
                        found.insert(key);
                    }
                }
            }
        }
        for b in &self.boundaries {
            for (facet, f) in b.facets.chunks_exact(npf).enumerate() {
                if !found.contains(&facet_key(f)) {
                    return Err(if npf == 2 {
                        MeshError::FacetNotOnCell {
                            name: b.name.clone(),
                            facet,
                            a: f[0],
                            b: f[1],
                        }
                    } else {
                        MeshError::FaceNotOnCell {
                            name: b.name.clone(),
                            facet,
                            nodes: f.to_vec(),
                        }
                    });
                }
            }
        }
        Ok(keyed)
    }

    /// Map from sorted facet key to `(cell, local facet)` for every cell facet (the first cell
    /// wins for interior facets).
    pub(crate) fn facet_map(&self) -> HashMap<[u32; 4], (u32, u8)> {
        let npf = self.kind.nodes_per_facet();
        let mut map = HashMap::with_capacity(self.num_cells() * self.kind.local_facets().len());
        for c in 0..self.num_cells() {
            let nodes = self.cell_nodes(c);
            for (k, lf) in self.kind.local_facets().iter().enumerate() {
                let mut f = [0u32; 4];
                for (m, &i) in lf.iter().enumerate() {
                    f[m] = nodes[i];
                }
                map.entry(facet_key(&f[..npf]))
                    .or_insert((c as u32, k as u8));
            }
        }
        map
    }

    /// Node indices of local facet `k` of cell `c`, in outward orientation.
    pub fn cell_facet(&self, c: usize, k: usize) -> Vec<u32> {
        let nodes = self.cell_nodes(c);
        self.kind.local_facets()[k]
            .iter()
            .map(|&i| nodes[i])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use crate::generate::{box_mesh, rectangle};
    use crate::{CellKind, Mesh};

    fn boundary_facets(m: &Mesh) -> usize {
        m.boundaries.iter().map(|b| b.num_facets(m.kind)).sum()
    }

    /// The boundary check keys only cell facets whose nodes all lie on the boundary, so its
    /// work is bounded by the boundary facets (which grow ×4 per refinement in 3D, ×2 in 2D),
    /// not by the cell facets (×8, ×4). This replaces a wall-clock limit on generating a large
    /// box (flaky on a loaded machine): counting is deterministic and machine-independent.
    #[test]
    fn boundary_check_keys_only_boundary_facets() {
        for kind in [
            CellKind::Tri3,
            CellKind::Quad4,
            CellKind::Tet4,
            CellKind::Hex8,
        ] {
            for n in [4, 8, 16] {
                let m = if kind.dim() == 3 {
                    box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], n, n, n, kind).unwrap()
                } else {
                    rectangle([0.0, 1.0], [0.0, 1.0], n, n, kind).unwrap()
                };
                let keyed = m.check_boundaries_counted().unwrap();
                let b = boundary_facets(&m);
                let all = m.num_cells() * kind.local_facets().len();
                // Every boundary facet is keyed at least once (it is found); besides those,
                // at most as many facets of boundary cells with all nodes on the boundary.
                assert!(
                    b <= keyed && keyed <= 2 * b,
                    "{kind:?} n = {n}: keyed {keyed} cell facets for {b} boundary facets"
                );
                // Quads and hexahedra: exactly the boundary facets.
                if matches!(kind, CellKind::Quad4 | CellKind::Hex8) {
                    assert_eq!(keyed, b, "{kind:?} n = {n}");
                }
                if n == 16 {
                    assert!(16 * keyed <= all, "{kind:?}: keyed {keyed} of {all}");
                }
            }
        }
        // No boundaries: nothing keyed.
        let m = rectangle([0.0, 1.0], [0.0, 1.0], 3, 3, CellKind::Quad4).unwrap();
        let bare = Mesh::new(m.dim, m.kind, m.points, m.cells, vec![]).unwrap();
        assert_eq!(bare.check_boundaries_counted(), Ok(0));
    }
}
