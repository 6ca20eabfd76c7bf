//! `lps-constants`: apparent E and ν of the solid-server's LPS, plain (`correction =
//! "none"`) and with the default position-aware correction, in the bulk and on bars with
//! free lateral faces, for 3D, plane strain and plane stress, printed as a markdown table
//! (issue 10; `shared/notes/lps-corrections.md` has the numpy reference).
//!
//! * Bulk: the Voigt stiffness of the central particle of a block of side 2m + 3 spacings
//!   from its energy density under uniform strains
//!   (`solid_server::correction::measure::bulk_stiffness`); E and ν along an axis, and
//!   E along the cube (square) diagonal over E along the axis.
//! * Bar: W × W (2D: W high) in section, 12δ long, u_x = ε x imposed on every particle (the
//!   state of a bar periodic along x), lateral displacements relaxed by conjugate
//!   gradients on the model's forces; E_app = 2W̄/ε² and ν_app from the lateral strain over
//!   the middle 4δ (`measure::bar`).
//!
//! Lattice spacing h = 1 mm, δ = m h, μ = 1 GPa, ν = 0.3. Plane-strain results are
//! converted to the material's E, ν. Acceptance (issue 10): with the correction, within
//! 2 % in the bulk and 5 % on the specimens.

use std::fmt::Write as _;

use anyhow::{Context, Result};
use clap::Parser;
use solid_server::correction::measure::{bar, bulk_stiffness, to_3d, Apparent};
use solid_server::{SolidConfig, SolidModel};

const H: f64 = 1.0e-3;
const MU: f64 = 1.0e9;
const NU: f64 = 0.3;

#[derive(Parser)]
#[command(about = "apparent E and ν of plain and corrected LPS, bulk and bars")]
struct Args {
    /// Cases: 3d, strain (plane strain), stress (plane stress).
    #[arg(long, value_delimiter = ',', default_value = "3d,strain,stress")]
    cases: Vec<String>,
    /// Horizons in spacings.
    #[arg(long, value_delimiter = ',', default_value = "3,4")]
    m: Vec<usize>,
    /// Influence function and partial volume pairs, as influence:pv.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "one:none,inverse_distance:lammps"
    )]
    weights: Vec<String>,
    /// Bar widths in horizons.
    #[arg(long, value_delimiter = ',', default_value = "1,4")]
    widths: Vec<usize>,
}

fn e0() -> f64 {
    2.0 * MU * (1.0 + NU)
}

fn config(
    case: &str,
    cells: [usize; 3],
    m: usize,
    infl: &str,
    pv: &str,
    corr: &str,
) -> Result<SolidConfig> {
    let k = e0() / (3.0 * (1.0 - 2.0 * NU));
    let (z, plane) = if case == "3d" {
        (
            format!("z = [0.0, {:e}]", cells[2] as f64 * H),
            String::new(),
        )
    } else {
        (String::new(), format!("plane = \"{case}\""))
    };
    let text = format!(
        "[lattice]\nx = [0.0, {:e}]\ny = [0.0, {:e}]\n{z}\nspacing = {H:e}\n\
         [material]\ndensity = 2000.0\nbulk_modulus = {k:e}\nshear_modulus = {MU:e}\n\
         critical_stretch = inf\n\
         [model]\n{plane}\nhorizon = {:e}\ninfluence = \"{infl}\"\npartial_volume = \"{pv}\"\n\
         correction = \"{corr}\"\n",
        cells[0] as f64 * H,
        cells[1] as f64 * H,
        m as f64 * H,
    );
    SolidConfig::from_toml_str(&text).context("config")
}

fn model(cfg: &SolidConfig) -> Result<SolidModel> {
    Ok(SolidModel::new(cfg, None)?)
}

/// (E/E0, ν, E_diag/E) of the bulk.
fn bulk(case: &str, m: usize, infl: &str, pv: &str, corr: &str) -> Result<(f64, f64, f64)> {
    let n = 2 * m + 3;
    let mut b = model(&config(case, [n, n, n], m, infl, pv, corr)?)?;
    let d = b.dim();
    let centre = (n as f64) * H / 2.0;
    let i = (0..b.num_particles())
        .min_by(|&p, &q| {
            let dist = |k: usize| {
                (0..d)
                    .map(|c| (b.positions()[k * d + c] - centre).powi(2))
                    .sum::<f64>()
            };
            dist(p).total_cmp(&dist(q))
        })
        .context("particles")?;
    let a = Apparent::from_stiffness(&bulk_stiffness(&mut b, i, 1e-6));
    let (e, nu) = to_3d(case == "strain", a.e, a.nu);
    Ok((e / e0(), nu, a.e_diag_ratio))
}

/// (E/E0, ν, CG iterations) of a bar `w` horizons wide.
fn specimen(
    case: &str,
    m: usize,
    w: usize,
    infl: &str,
    pv: &str,
    corr: &str,
) -> Result<(f64, f64, usize)> {
    let (wc, l) = (w * m, 12 * m);
    let mut b = model(&config(case, [l, wc, wc], m, infl, pv, corr)?)?;
    let delta = m as f64 * H;
    let r = bar(&mut b, 1e-6, [4.0 * delta, 8.0 * delta], 1e-10, 20_000);
    let (e, nu) = to_3d(case == "strain", r.e, r.nu);
    Ok((e / e0(), nu, r.iterations))
}

fn main() -> Result<()> {
    let args = Args::parse();
    let mut table = String::new();
    writeln!(
        table,
        "| case | ω | PV | m | body | plain E/E0 | plain ν | plain E_diag/E | corrected E/E0 | corrected ν | corrected E_diag/E | corrected within tolerance |"
    )?;
    writeln!(
        table,
        "|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---|"
    )?;
    let mut worst: (f64, f64) = (0.0, 0.0);
    for case in &args.cases {
        for wts in &args.weights {
            let (infl, pv) = wts
                .split_once(':')
                .with_context(|| format!("`{wts}` is not influence:pv"))?;
            for &m in &args.m {
                eprintln!("{case} {infl} {pv} m={m}: bulk ...");
                let p = bulk(case, m, infl, pv, "none")?;
                let c = bulk(case, m, infl, pv, "position_aware")?;
                let dev = (c.0 - 1.0).abs().max((c.1 / NU - 1.0).abs());
                worst.0 = worst.0.max(dev);
                writeln!(
                    table,
                    "| {case} | {infl} | {pv} | {m} | bulk | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {} |",
                    p.0,
                    p.1,
                    p.2,
                    c.0,
                    c.1,
                    c.2,
                    if dev <= 0.02 { "yes (2 %)" } else { "NO" }
                )?;
                for &w in &args.widths {
                    eprintln!("{case} {infl} {pv} m={m}: bar {w}δ ...");
                    let p = specimen(case, m, w, infl, pv, "none")?;
                    let c = specimen(case, m, w, infl, pv, "position_aware")?;
                    let dev = (c.0 - 1.0).abs().max((c.1 / NU - 1.0).abs());
                    if w >= 4 {
                        worst.1 = worst.1.max(dev);
                    }
                    writeln!(
                        table,
                        "| {case} | {infl} | {pv} | {m} | bar {w}δ | {:.4} | {:.4} | | {:.4} | {:.4} | | {} |",
                        p.0,
                        p.1,
                        c.0,
                        c.1,
                        match (w >= 4, dev <= 0.05) {
                            (true, true) => "yes (5 %)",
                            (true, false) => "NO",
                            (false, _) => "(thin: not in the acceptance)",
                        }
                    )?;
                }
            }
        }
    }
    println!("{table}");
    println!(
        "Input ν = {NU}. Corrected, worst relative deviation of E or ν: bulk {:.2} % (accept 2 %), bars ≥ 4δ {:.2} % (accept 5 %).",
        100.0 * worst.0,
        100.0 * worst.1
    );
    Ok(())
}
