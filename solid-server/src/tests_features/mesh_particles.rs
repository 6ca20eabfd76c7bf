//! Particles at mesh cell centroids: a box mesh equals the lattice, cell counts and
//! volumes of rectangle and tet meshes, layered mesh regions as blocks.

use super::*;
use nalgebra::Matrix3;

// ---------------------------------------------------------------------------------------
// 6. Particles from a mesh.
// ---------------------------------------------------------------------------------------

#[test]
fn box_mesh_particles_equal_the_lattice() {
    // Structured hex8 box 10a × 10a × 10a: one particle per cell at its centroid, volume
    // a³; the cell-centroid body is the simple cubic lattice (in Morton order), so under
    // a homogeneous gradient θ = tr H at interior particles (1e-6) and the whole force
    // density equals the lattice model's, particle by particle (1e-9 of max |f|).
    #[rustfmt::skip]
    let h = Matrix3::new(
        2e-7, -1e-7, 0.5e-7,
        1e-7, 3e-7, -2e-7,
        0.0, 1.5e-7, -1e-7,
    );
    let centre = [5.0e-3; 3];
    let lattice = cube(10, "one", "");
    let mut cfg = lattice.clone();
    cfg.lattice = None;
    cfg.mesh = Some(mesh::MeshSpec::Box {
        cell: mesh::CellKind::Hex8,
        x: [0.0, 10.0e-3],
        y: [0.0, 10.0e-3],
        z: [0.0, 10.0e-3],
        nx: 10,
        ny: 10,
        nz: 10,
    });
    with_gradient(&mut cfg, &h, &centre);
    let mut lat = lattice;
    with_gradient(&mut lat, &h, &centre);

    let cells = cfg
        .mesh
        .as_ref()
        .expect("mesh")
        .generate()
        .expect("mesh")
        .num_cells();
    let mut m = crate::test_support::model(&cfg).expect("mesh model");
    let mut ml = crate::test_support::model(&lat).expect("lattice model");
    assert_eq!((m.dim(), m.num_particles(), cells), (3, 1000, 1000));
    let vol: f64 = m.volumes().iter().sum();
    assert!((vol / 1.0e-6 - 1.0).abs() < 1e-12, "{vol}");
    assert!(m
        .volumes()
        .iter()
        .all(|v| (v / A.powi(3) - 1.0).abs() < 1e-12));
    assert_eq!(m.num_directed_bonds(), ml.num_directed_bonds());

    m.evaluate_forces();
    ml.evaluate_forces();
    let tr = h.trace();
    let (mut interior, mut worst_theta, mut worst_f) = (0, 0.0f64, 0.0f64);
    let f_scale = max_abs(ml.force_density());
    for i in 0..m.num_particles() {
        let p = &m.positions()[3 * i..3 * i + 3];
        // The lattice site with the same position (raster order, x fastest).
        let ix: Vec<usize> = p.iter().map(|v| (v / A - 0.5).round() as usize).collect();
        let j = ix[0] + 10 * (ix[1] + 10 * ix[2]);
        for (k, pk) in p.iter().enumerate() {
            assert!(
                (pk - ml.positions()[3 * j + k]).abs() < 1e-15,
                "particle {i}"
            );
            let df = m.force_density()[3 * i + k] - ml.force_density()[3 * j + k];
            worst_f = worst_f.max(df.abs() / f_scale);
        }
        if depth(&m, i, &[10.0e-3; 3]) > 3.1 * A {
            interior += 1;
            worst_theta = worst_theta.max((m.dilatation()[i] - tr).abs() / tr.abs());
        }
    }
    eprintln!("box mesh: θ vs tr H at {interior} interior particles, worst {worst_theta:.2e}; f vs lattice {worst_f:.2e}");
    assert_eq!(interior, 64);
    assert!(worst_theta < 1e-6, "{worst_theta}");
    assert!(worst_f < 1e-9, "{worst_f}");
    assert!(f_scale > 0.0);
}

#[test]
fn rectangle_and_tet_meshes_count_cells_and_conserve_volume() {
    // Unstructured-centroid meshes: particle count = cell count (tri3: 2 per quad, tet4: 6
    // per hex), volumes sum to the domain's to 1e-12.
    let cases = [
        (
            "[mesh]\ngenerator = \"rectangle\"\ncell = \"quad4\"\nx = [0.0, 12.0e-3]\ny = [0.0, 5.0e-3]\nnx = 12\nny = 5\n\
             [model]\nplane = \"stress\"\n",
            60,
            12.0e-3 * 5.0e-3,
        ),
        (
            "[mesh]\ngenerator = \"rectangle\"\ncell = \"tri3\"\nx = [0.0, 12.0e-3]\ny = [0.0, 5.0e-3]\nnx = 12\nny = 5\n\
             [model]\nplane = \"strain\"\n",
            120,
            12.0e-3 * 5.0e-3,
        ),
        (
            "[mesh]\ngenerator = \"box\"\ncell = \"tet4\"\nx = [0.0, 4.0e-3]\ny = [0.0, 3.0e-3]\nz = [0.0, 5.0e-3]\nnx = 4\nny = 3\nnz = 5\n\
             [model]\n",
            360,
            60.0e-9,
        ),
    ];
    for (mesh, count, volume) in cases {
        let cfg = parse(&format!(
            "{mesh}horizon = {DELTA:e}\ninfluence = \"one\"\n\
             [material]\ndensity = 2500.0\nbulk_modulus = 1.0e10\nshear_modulus = 6.0e9\ncritical_stretch = inf\n"
        ));
        let cells = cfg
            .mesh
            .as_ref()
            .expect("mesh")
            .generate()
            .expect("mesh")
            .num_cells();
        let m = crate::test_support::model(&cfg).expect("model");
        let vol: f64 = m.volumes().iter().sum();
        eprintln!(
            "mesh: {} particles, volume relative error {:.2e}",
            m.num_particles(),
            (vol / volume - 1.0).abs()
        );
        assert_eq!((m.num_particles(), cells), (count, count));
        assert!((vol / volume - 1.0).abs() < 1e-12, "{vol} vs {volume}");
        let mass: f64 = m.masses().iter().sum();
        assert!((mass / (2500.0 * volume) - 1.0).abs() < 1e-12);
    }
}

#[test]
fn layered_mesh_regions_become_blocks() {
    // Layered quad4 rectangle: `lower` 3 cells over 3 mm, `upper` 2 cells over 2 mm; block
    // `top` selects the `upper` region: particles above y = 3 mm are block 1.
    let cfg = parse(
        "[mesh]\ngenerator = \"layered_rectangle\"\ncell = \"quad4\"\nx = [0.0, 6.0e-3]\ny0 = 0.0\nnx = 6\n\
         layers = [{ name = \"lower\", thickness = 3.0e-3, cells = 3 }, { name = \"upper\", thickness = 2.0e-3, cells = 2 }]\n\
         [material]\ndensity = 2500.0\nbulk_modulus = 1.0e10\nshear_modulus = 6.0e9\ncritical_stretch = inf\n\
         [[block]]\nname = \"top\"\nmesh_region = \"upper\"\n\
         [block.material]\ndensity = 4000.0\nbulk_modulus = 1.0e10\nshear_modulus = 6.0e9\ncritical_stretch = inf\n\
         [model]\nplane = \"strain\"\nhorizon = 3.015e-3\ninfluence = \"one\"\n",
    );
    let m = crate::test_support::model(&cfg).expect("model");
    assert_eq!(m.num_particles(), 30);
    assert_eq!(m.block_names(), ["default".to_string(), "top".to_string()]);
    for i in 0..30 {
        let y = m.positions()[2 * i + 1];
        assert_eq!(
            m.block_ids()[i],
            u32::from(y > 3.0e-3),
            "particle {i} at y = {y}"
        );
    }
    let mass: f64 = m.masses().iter().sum();
    let want = 2500.0 * 18.0e-6 + 4000.0 * 12.0e-6;
    assert!((mass / want - 1.0).abs() < 1e-12, "{mass} vs {want}");
}
