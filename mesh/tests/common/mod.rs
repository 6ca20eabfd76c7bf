#![allow(dead_code)]
use std::collections::HashMap;

use mesh::{facet, Mesh};

/// Sorted node key of a facet.
pub fn key(f: &[u32]) -> Vec<u32> {
    let mut k = f.to_vec();
    k.sort_unstable();
    k
}

/// Every boundary facet is a facet of some cell, and its outward normal points away from that
/// cell's centroid. Returns the number of facets checked.
pub fn check_outward(m: &Mesh) -> usize {
    let mut owner: HashMap<Vec<u32>, usize> = HashMap::new();
    for c in 0..m.num_cells() {
        let nodes = m.cell_nodes(c);
        for lf in m.kind.local_facets() {
            let f: Vec<u32> = lf.iter().map(|&i| nodes[i]).collect();
            owner.entry(key(&f)).or_insert(c);
        }
    }
    let npf = m.kind.nodes_per_facet();
    let mut n = 0;
    for b in &m.boundaries {
        for f in b.facets.chunks_exact(npf) {
            let c = *owner
                .get(&key(f))
                .unwrap_or_else(|| panic!("{}: {f:?} not a cell facet", b.name));
            let x = m.facet_coords(f);
            let normal = facet::facet_outward_normal(m.kind.facet_kind(), &x, m.dim);
            let cc = m.cell_centroid(c);
            let mut dot = 0.0;
            for d in 0..m.dim {
                let fc: f64 = (0..npf).map(|k| x[k * m.dim + d]).sum::<f64>() / npf as f64;
                dot += normal[d] * (fc - cc[d]);
            }
            assert!(
                dot > 0.0,
                "boundary {} facet {f:?} points inward ({dot})",
                b.name
            );
            n += 1;
        }
    }
    n
}

/// Volume of the cells of one region.
pub fn region_volume(m: &Mesh, name: &str) -> f64 {
    let id = m
        .region_id(name)
        .unwrap_or_else(|| panic!("no region {name}"));
    (0..m.num_cells())
        .filter(|&c| m.cell_regions[c] == id)
        .map(|c| m.cell_volume(c))
        .sum()
}
