//! The Jacobian's sparsity: the particles within two bonds of each particle, its
//! distance-2 colouring (one force pass per colour and component) and METIS's nested
//! dissection of it.

use crate::bond_list::BondList;

/// Per particle, the sorted particles within two bonds of it (itself included), over every
/// bond present (broken ones too, so the pattern never changes).
#[derive(Debug, Clone, PartialEq)]
pub struct TwoBondPattern {
    pub(super) offsets: Vec<usize>,
    pub(super) neighbours: Vec<u32>,
}

impl TwoBondPattern {
    pub fn new(bonds: &BondList) -> TwoBondPattern {
        let n = bonds.num_particles();
        let mut family: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (i, f) in family.iter_mut().enumerate() {
            bonds.for_each(i, |b| f.push(b.j as u32));
        }
        let mut mark = vec![u32::MAX; n];
        let mut offsets = Vec::with_capacity(n + 1);
        let mut neighbours = Vec::new();
        offsets.push(0);
        for i in 0..n {
            let start = neighbours.len();
            let mut visit = |k: u32, out: &mut Vec<u32>| {
                if mark[k as usize] != i as u32 {
                    mark[k as usize] = i as u32;
                    out.push(k);
                }
            };
            visit(i as u32, &mut neighbours);
            for &j in &family[i] {
                visit(j, &mut neighbours);
                for &k in &family[j as usize] {
                    visit(k, &mut neighbours);
                }
            }
            neighbours[start..].sort_unstable();
            offsets.push(neighbours.len());
        }
        TwoBondPattern {
            offsets,
            neighbours,
        }
    }

    pub fn num_particles(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The particles within two bonds of `i`, sorted.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.neighbours[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Position of `j` in [`Self::of`]`(i)`.
    pub(super) fn slot(&self, i: usize, j: usize) -> Option<usize> {
        self.of(i).binary_search(&(j as u32)).ok()
    }

    /// METIS's nested-dissection ordering of the particles over this pattern, or of
    /// those `keep` marks over their part of it (the particles in elimination order), or
    /// `None` if METIS fails.
    pub(super) fn nested_dissection(&self, keep: Option<&[bool]>) -> Option<Vec<usize>> {
        use metis_order::Idx;
        let n = self.num_particles();
        let kept = |i: usize| keep.is_none_or(|k| k[i]);
        let mut local = vec![usize::MAX; n];
        let mut global = Vec::new();
        for i in (0..n).filter(|&i| kept(i)) {
            local[i] = global.len();
            global.push(i);
        }
        let mut xadj: Vec<Idx> = Vec::with_capacity(global.len() + 1);
        let mut adjncy: Vec<Idx> = Vec::new();
        xadj.push(0);
        for &i in &global {
            for &j in self.of(i) {
                if j as usize != i && kept(j as usize) {
                    adjncy.push(Idx::try_from(local[j as usize]).ok()?);
                }
            }
            xadj.push(Idx::try_from(adjncy.len()).ok()?);
        }
        if global.is_empty() {
            return Some(Vec::new());
        }
        let order = metis_order::node_nd(xadj, adjncy)?;
        Some(order.into_iter().map(|k| global[k]).collect())
    }

    /// Greedy distance-2 colouring: particles of one colour share no row of the pattern,
    /// so one perturbation per colour (and component) gives all their columns. In index
    /// order, so deterministic. Returns (colour of each particle, number of colours).
    pub fn colouring(&self) -> (Vec<u32>, u32) {
        let n = self.num_particles();
        let mut colour = vec![u32::MAX; n];
        let mut forbidden: Vec<usize> = Vec::new();
        let mut ncolours = 0u32;
        for j in 0..n {
            for &i in self.of(j) {
                for &k in self.of(i as usize) {
                    let c = colour[k as usize];
                    if c != u32::MAX {
                        if forbidden.len() <= c as usize {
                            forbidden.resize(c as usize + 1, usize::MAX);
                        }
                        forbidden[c as usize] = j;
                    }
                }
            }
            let c = (0..)
                .find(|&c| forbidden.get(c).is_none_or(|&f| f != j))
                .expect("a colour");
            colour[j] = c as u32;
            ncolours = ncolours.max(c as u32 + 1);
        }
        (colour, ncolours)
    }
}
