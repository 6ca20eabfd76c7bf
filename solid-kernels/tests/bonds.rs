//! The neighbour search and the blocked bond store against brute force.

use solid_kernels::bond_list::*;
use solid_kernels::neighbors::*;
use solid_kernels::testing::lcg;

// ---- neighbors

fn lattice(nx: usize, ny: usize, h: f64) -> Vec<f64> {
    let mut x = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            x.push((ix as f64 + 0.5) * h);
            x.push((iy as f64 + 0.5) * h);
        }
    }
    x
}

#[test]
fn cell_list_matches_brute_force_on_lattice() {
    let h = 1.0e-3;
    let x = lattice(13, 9, h);
    for delta in [1.0 * h, 1.5 * h, 2.0 * h, 3.0 * h, 3.015 * h, 4.2 * h] {
        let a = build_bonds(2, &x, delta);
        let b = build_bonds_brute_force(2, &x, delta);
        assert_eq!(a, b, "delta = {delta}");
    }
    // Interior family sizes for the usual horizons of a square lattice.
    let a = build_bonds(2, &x, 3.015 * h);
    let centre = 4 * 13 + 6;
    assert_eq!(a.range(centre).len(), 28);
    let a = build_bonds(2, &x, 1.0 * h);
    assert_eq!(
        a.range(centre).len(),
        4,
        "sites exactly on the horizon are included"
    );
}

#[test]
fn cell_list_matches_brute_force_on_scattered_points() {
    // Deterministic pseudo-random points (LCG), 2D and 3D.
    let mut rnd = lcg(12345);
    for dim in [2usize, 3] {
        let x: Vec<f64> = (0..300 * dim).map(|_| rnd()).collect();
        for delta in [0.05, 0.17, 0.6] {
            let a = build_bonds(dim, &x, delta);
            let b = build_bonds_brute_force(dim, &x, delta);
            assert_eq!(a, b, "dim {dim} delta {delta}");
        }
    }
}

#[test]
fn twins_exist_and_lengths_match_bitwise() {
    let x = lattice(10, 7, 1.0e-3);
    let b = build_bonds(2, &x, 3.015e-3);
    let rev = reverse_index(&b);
    for (k, &r) in rev.iter().enumerate() {
        assert_ne!(r, usize::MAX);
        assert_eq!(rev[r], k);
        assert_eq!(b.length[k].to_bits(), b.length[r].to_bits());
    }
}

// ---- bond_list

/// Every family of `bl` equals the reference CSR family as a set (lengths in f32).
fn assert_same_families(bl: &BondList, reference: &Bonds) {
    assert_eq!(bl.num_directed(), reference.num_directed());
    for i in 0..bl.num_particles() {
        let mut got: Vec<(usize, f32)> = bl.family(i).iter().map(|b| (b.j, b.r0 as f32)).collect();
        got.sort_by_key(|p| p.0);
        let want: Vec<(usize, f32)> = reference
            .range(i)
            .map(|b| (reference.neighbor[b] as usize, reference.length[b] as f32))
            .collect();
        assert_eq!(got, want, "family of {i}");
    }
}

/// A 2D lattice with a hole and a jitter region: every family equals the reference
/// CSR family as a set, regular slots really are j = base + lane, and ids round-trip.
#[test]
fn families_match_the_reference_search() {
    let (nx, ny, h) = (23usize, 17usize, 1.0);
    let mut pos = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            if (8..11).contains(&ix) && (5..9).contains(&iy) {
                continue; // hole
            }
            let jit = if ix > 17 {
                0.013 * ((ix * 7 + iy * 3) % 5) as f64
            } else {
                0.0
            };
            pos.extend_from_slice(&[ix as f64 * h + jit, iy as f64 * h - jit]);
        }
    }
    let delta = 3.015 * h;
    let bl = build_bond_list(2, &pos, delta, &|_, _| true);
    let reference = build_bonds(2, &pos, delta);
    let (nreg, nirr) = bl.slot_counts();
    assert!(
        nreg > 0 && nirr > 0,
        "both slot kinds exercised: {nreg}, {nirr}"
    );
    assert_same_families(&bl, &reference);
    let mut seen = vec![false; bl.id_bound()];
    for i in 0..bl.num_particles() {
        for b in bl.family(i) {
            assert!(!seen[b.id], "id {} handed out twice", b.id);
            seen[b.id] = true;
            assert!(bl.intact(b.id));
        }
    }
    let mut bl2 = bl.clone();
    let id = bl2.family(100)[3].id;
    bl2.break_bond(id);
    assert!(!bl2.intact(id));
    assert_eq!(bl2.count_broken(), 1);
    assert_eq!(
        bl2.intact_flags().iter().filter(|&&x| x).count(),
        bl.num_directed() - 1
    );
}

/// A clean 3D lattice in raster order: almost every bond sits in a regular slot.
#[test]
fn lattice_bonds_are_regular() {
    let (nx, ny, nz) = (16usize, 9usize, 7usize);
    let mut pos = Vec::new();
    for iz in 0..nz {
        for iy in 0..ny {
            for ix in 0..nx {
                pos.extend_from_slice(&[ix as f64 * 0.5, iy as f64 * 0.5, iz as f64 * 0.5]);
            }
        }
    }
    let bl = build_bond_list(3, &pos, 3.015 * 0.5, &|_, _| true);
    let in_regular = bl.bonds_in_regular_slots();
    assert!(
        in_regular as f64 > 0.95 * bl.num_directed() as f64,
        "{in_regular} of {} bonds in regular slots",
        bl.num_directed()
    );
}

/// Random points (no lattice structure): the same families as the brute-force search.
#[test]
fn random_points_match_the_brute_force_search() {
    let mut rnd = lcg(99);
    for dim in [2usize, 3] {
        let x: Vec<f64> = (0..400 * dim).map(|_| rnd()).collect();
        let a = build_bonds_brute_force(dim, &x, 0.21);
        let b = build_bond_list(dim, &x, 0.21, &|_, _| true);
        assert_same_families(&b, &a);
    }
}

#[test]
fn par_blocks_visits_every_block_once() {
    let pos: Vec<f64> = (0..1000).flat_map(|i| [i as f64, 0.0]).collect();
    let mut bl = build_bond_list(2, &pos, 2.5, &|_, _| true);
    let mut out = vec![0.0; 1000];
    let total = bl.par_blocks(&mut out, 1, &|b, _, _, _, o| {
        for (k, v) in o.iter_mut().enumerate() {
            *v = (b * LANES + k) as f64;
        }
        1
    });
    assert_eq!(total as usize, 1000usize.div_ceil(LANES));
    assert!(out.iter().enumerate().all(|(i, v)| *v == i as f64));
}

/// The lattice stencil finds the same bonds as the cell list, bit for bit, in 2D and 3D,
/// for horizons on and off lattice distances, at an offset origin (positions that are
/// not multiples of the spacing), and with a bond rule (two blocks, no bonds across).
#[test]
fn lattice_stencil_gives_the_cell_list_bonds() {
    let cases: [([usize; 3], usize, f64, f64); 6] = [
        ([23, 17, 1], 2, 3.015, 0.0),
        ([23, 17, 1], 2, 2.0, 0.0),
        ([40, 3, 1], 2, 4.5, 0.031),
        ([1, 30, 1], 2, 1.5, 0.0),
        ([9, 8, 7], 3, 3.015, 0.0),
        ([6, 5, 11], 3, 2.0, 0.017),
    ];
    for (counts, dim, horizon_in_spacings, origin) in cases {
        let h = 7.0e-5;
        let mut pos = Vec::new();
        for iz in 0..counts[2] {
            for iy in 0..counts[1] {
                for ix in 0..counts[0] {
                    let x = [ix, iy, iz].map(|i| origin + (i as f64 + 0.5) * h);
                    pos.extend_from_slice(&x[..dim]);
                }
            }
        }
        let horizon = horizon_in_spacings * h;
        let left = |i: usize| pos[i * dim] < origin + 0.4 * counts[0] as f64 * h;
        let rules: [&(dyn Fn(usize, usize) -> bool + Sync); 2] =
            [&|_, _| true, &|i, j| left(i) == left(j)];
        for keep in rules {
            let cells = build_bond_list(dim, &pos, horizon, keep);
            let stencil = build_lattice_bond_list(dim, &pos, counts, h, horizon, keep);
            assert!(cells.num_directed() > 0);
            assert_eq!(
                stencil, cells,
                "{counts:?} in {dim}D, horizon {horizon_in_spacings} h"
            );
        }
    }
}
