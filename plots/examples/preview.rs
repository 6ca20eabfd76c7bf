//! Writes sample plots of every kind into a directory, to look at them:
//! `cargo run -p plots --example preview -- OUT_DIR [QOI_CSV]`.

use std::path::PathBuf;

use proto::{CellBlock, CellKind, MeshGeometry, ParticleGeometry};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1);
    let out = PathBuf::from(args.next().ok_or("usage: preview OUT_DIR [QOI_CSV]")?);
    std::fs::create_dir_all(&out)?;

    // QoI series: the given csv, or a made-up one with a gap and a constant column.
    let csv = match args.next() {
        Some(p) => PathBuf::from(p),
        None => {
            let p = out.join("qoi.csv");
            let mut text =
                String::from("window,time [s],flow.flux_top [m^2/s],solid.max_damage [-]\n");
            for w in 1..=40u32 {
                let t = 0.25 * w as f64;
                let flux = if w == 17 {
                    f64::NAN
                } else {
                    1e-6 * (1.0 - (-t / 3.0).exp())
                };
                text += &format!("{w},{t:e},{flux:e},{:e}\n", 0.4f64);
            }
            std::fs::write(&p, text)?;
            p
        }
    };
    for f in plots::qoi_plots(&csv, &out)? {
        println!("{}", f.display());
    }

    // A 2D plate of 120 x 60 particles with a damaged band and a stretching displacement.
    let (nx, ny, h) = (120usize, 60usize, 0.01);
    let mut positions = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            positions.extend([(i as f64 + 0.5) * h, (j as f64 + 0.5) * h]);
        }
    }
    let n = nx * ny;
    let plate = ParticleGeometry {
        dim: 2,
        positions,
        volumes: vec![h * h; n],
        block_ids: vec![0; n],
        block_names: vec!["rock".into()],
    };
    let damage: Vec<f64> = plate
        .positions
        .chunks(2)
        .map(|p| {
            let d = (p[0] - 0.6 - 0.3 * (p[1] - 0.3)).abs();
            (1.0 - d / 0.08).clamp(0.0, 1.0) * (p[1] / 0.6)
        })
        .collect();
    let u: Vec<f64> = plate
        .positions
        .chunks(2)
        .flat_map(|p| [2e-5 * (p[0] - 0.6), -1e-5 * p[1]])
        .collect();
    let path = out.join("particle_damage.png");
    plots::particle_map(&plate, &damage, Some(&u), "solid damage", "-", &path)?;
    println!("{}", path.display());

    // A 2D quad mesh of [0, 2] x [0, 1] with a pressure bump, and the same as triangles.
    let (mx, my) = (40usize, 20usize);
    let mut points = Vec::new();
    for j in 0..=my {
        for i in 0..=mx {
            let x = 2.0 * i as f64 / mx as f64;
            let y = j as f64 / my as f64;
            points.extend([x + 0.02 * (3.0 * y).sin(), y]);
        }
    }
    let v = |i: usize, j: usize| (j * (mx + 1) + i) as u32;
    let mut quads = Vec::new();
    let mut tris = Vec::new();
    for j in 0..my {
        for i in 0..mx {
            let q = [v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)];
            quads.extend(q);
            tris.extend([q[0], q[1], q[2], q[0], q[2], q[3]]);
        }
    }
    let pressure: Vec<f64> = points
        .chunks(2)
        .map(|p| 1e6 + 5e5 * (-((p[0] - 0.7).powi(2) + (p[1] - 0.5).powi(2)) / 0.05).exp())
        .collect();
    for (name, kind, cells) in [
        ("quad", CellKind::Quad4, quads),
        ("tri", CellKind::Tri3, tris),
    ] {
        let cells_n = cells.len() / kind.nodes_per_cell();
        let mesh = MeshGeometry {
            dim: 2,
            points: points.clone(),
            blocks: vec![CellBlock {
                kind,
                cells,
                regions: vec![0; cells_n],
            }],
            region_names: vec!["domain".into()],
            boundaries: vec![],
        };
        let path = out.join(format!("mesh_pressure_{name}.png"));
        plots::mesh_map(
            &mesh,
            &pressure,
            &format!("flow pressure ({name})"),
            "Pa",
            &path,
        )?;
        println!("{}", path.display());
    }

    // A coarse 2D quad mesh (cells large enough to show their edges).
    let coarse = MeshGeometry {
        dim: 2,
        points: vec![0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 1.0, 1.2, 2.0, 1.0],
        blocks: vec![CellBlock {
            kind: CellKind::Quad4,
            cells: vec![0, 1, 4, 3, 1, 2, 5, 4],
            regions: vec![0, 0],
        }],
        region_names: vec!["domain".into()],
        boundaries: vec![],
    };
    let path = out.join("mesh_coarse.png");
    plots::mesh_map(
        &coarse,
        &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
        "coarse quads",
        "Pa",
        &path,
    )?;
    println!("{}", path.display());

    // A 3D hex mesh of [0, 1]^2 x [0, 0.5], pressure varying in x, y and z.
    let k = 12usize;
    let mut p3 = Vec::new();
    for c in 0..=k / 2 {
        for b in 0..=k {
            for a in 0..=k {
                p3.extend([
                    a as f64 / k as f64,
                    b as f64 / k as f64,
                    c as f64 / k as f64,
                ]);
            }
        }
    }
    let w = |a: usize, b: usize, c: usize| (c * (k + 1) * (k + 1) + b * (k + 1) + a) as u32;
    let mut hexes = Vec::new();
    for c in 0..k / 2 {
        for b in 0..k {
            for a in 0..k {
                hexes.extend([
                    w(a, b, c),
                    w(a + 1, b, c),
                    w(a + 1, b + 1, c),
                    w(a, b + 1, c),
                    w(a, b, c + 1),
                    w(a + 1, b, c + 1),
                    w(a + 1, b + 1, c + 1),
                    w(a, b + 1, c + 1),
                ]);
            }
        }
    }
    let cells_n = hexes.len() / 8;
    let cube = MeshGeometry {
        dim: 3,
        points: p3,
        blocks: vec![CellBlock {
            kind: CellKind::Hex8,
            cells: hexes,
            regions: vec![0; cells_n],
        }],
        region_names: vec!["domain".into()],
        boundaries: vec![],
    };
    let p3v: Vec<f64> = cube.points.chunks(3).map(|p| p[0] * p[1] + p[2]).collect();
    let path = out.join("mesh_pressure_3d.png");
    plots::mesh_map(&cube, &p3v, "flow pressure (3D, top view)", "Pa", &path)?;
    println!("{}", path.display());

    // 3D particles: 30 x 30 x 5, damage larger on top.
    let mut pos3 = Vec::new();
    for c in 0..5 {
        for b in 0..30 {
            for a in 0..30 {
                pos3.extend([
                    (a as f64 + 0.5) * 0.02,
                    (b as f64 + 0.5) * 0.02,
                    (c as f64 + 0.5) * 0.02,
                ]);
            }
        }
    }
    let n3 = pos3.len() / 3;
    let block = ParticleGeometry {
        dim: 3,
        positions: pos3,
        volumes: vec![0.02f64.powi(3); n3],
        block_ids: vec![0; n3],
        block_names: vec!["rock".into()],
    };
    let d3: Vec<f64> = block
        .positions
        .chunks(3)
        .map(|p| p[2] * 10.0 * p[0])
        .collect();
    let path = out.join("particle_damage_3d.png");
    plots::particle_map(
        &block,
        &d3,
        None,
        "solid damage (3D, top layer)",
        "-",
        &path,
    )?;
    println!("{}", path.display());
    Ok(())
}
