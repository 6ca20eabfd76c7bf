//! `solid-bench`: the LAMMPS peri/lps notched brittle plate
//! (`shared/bench/lammps/in.lps_plate`) run by our solid-server library and by
//! LAMMPS in the same run, at several sizes, on 1 and 2 threads/ranks. Prints
//! directed bond-updates per second per core, the 2-thread speedup, peak memory
//! per particle and both codes' broken-bond counts.
//!
//! The problem is reproduced exactly: simple cubic lattice of spacing a = 0.5 mm,
//! n x (n+1) x 12 sites, the notch row deleted, δ = 3.015a, ω = 1/r, LAMMPS's
//! partial-volume factor, K = 12 GPa, μ = 9 GPa, s0 = 5e-4, the uniaxial-stress
//! pre-strain ε0 = 4e-4 about the lattice centre, grips (3 rows at each end) held,
//! velocity Verlet with Δt = 5e-8 s. Each of our runs is a child process of its
//! own (`--single`) so its peak RSS is its own.
//!
//! Our runs come twice: with `correction = "none"` (plain LPS, the LAMMPS parity run:
//! same broken bonds) and with the default position-aware correction (other weights, so
//! another crack; it runs the portable loops, never the AVX-512 ones). Each gets its own
//! ratio to LAMMPS.
//!
//! LAMMPS's pair time also holds its short-range contact forces, which we do not
//! compute. The `LAMMPS no contact` row separates them: the same input with
//! `neigh_modify exclude type 1 1` before the timed run, which empties the contact
//! neighbour list while the bond families (built by the earlier `run 0`) stay.

use std::fmt::Write as _;
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use continua_bench::peak_rss_mb;
use serde::{Deserialize, Serialize};
use solid_server::config::Correction;
use solid_server::{SolidConfig, SolidModel};

const A: f64 = 5.0e-4;
const NZ: usize = 12;
const DT: f64 = 5.0e-8;

#[derive(Parser)]
#[command(about = "solid-server vs LAMMPS peri/lps on the notched plate")]
struct Args {
    /// Plate sizes n (multiples of 4) with their step counts, as n:steps.
    #[arg(long, value_delimiter = ',', default_value = "40:200,80:100")]
    cases: Vec<String>,
    /// LAMMPS runner (installs Debian's lammps if missing); empty to skip LAMMPS.
    #[arg(long, default_value = "../shared/bench/lammps/run.sh")]
    lammps: String,
    /// Our corrections to run (`none` = plain LPS, the LAMMPS parity run;
    /// `position_aware` = the default correction).
    #[arg(long, value_delimiter = ',', default_value = "none,position_aware")]
    corrections: Vec<String>,
    #[arg(long, hide = true, default_value = "none")]
    correction: String,
    #[arg(long, hide = true)]
    single: bool,
    #[arg(long, hide = true, default_value_t = 40)]
    n: usize,
    #[arg(long, hide = true, default_value_t = 10)]
    steps: usize,
}

#[derive(Debug, Serialize, Deserialize)]
struct Run {
    particles: usize,
    directed_bonds: u64,
    steps: usize,
    loop_seconds: f64,
    broken_bonds: f64,
    damage_sum: f64,
    damaged_over_0_3: usize,
    /// Largest x (in sites) of a site with damage > 0.3; none before any damage.
    crack_tip_sites: Option<f64>,
    peak_rss_mb: f64,
    /// Our bond layout (absent for LAMMPS).
    #[serde(default)]
    layout: Option<Layout>,
}

/// How the solid-server stored the bonds ([`solid_server::BondList`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Layout {
    regular_share: f64,
    bonds_per_slot: f64,
    bond_store_bytes_per_particle: f64,
    /// Share of the regular slots whose lanes share their corrected weights (0 without
    /// the correction).
    #[serde(default)]
    uniform_slot_share: f64,
    /// Distinct weight sets of those slots.
    #[serde(default)]
    uniform_weight_sets: usize,
}

impl Run {
    fn bond_updates_per_second(&self) -> f64 {
        self.directed_bonds as f64 * self.steps as f64 / self.loop_seconds
    }
    fn bytes_per_particle(&self) -> f64 {
        self.peak_rss_mb * 1024.0 * 1024.0 / self.particles as f64
    }
}

/// The `correction` value of a command-line name.
fn correction(name: &str) -> Result<Correction> {
    match name {
        "none" => Ok(Correction::None),
        "position_aware" | "pals" => Ok(Correction::PositionAware),
        _ => bail!("unknown correction `{name}` (none, position_aware)"),
    }
}

fn single(n: usize, steps: usize, corr: &str) -> Result<()> {
    let mut cfg: SolidConfig =
        toml::from_str(&solid_server::anchor::lammps_plate(n, NZ)).context("plate config")?;
    cfg.model.correction = correction(corr)?;
    cfg.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut model = SolidModel::new(&cfg, None)?;
    let layout = {
        let b = model.bonds();
        let (reg, irr) = b.slot_counts();
        Layout {
            regular_share: b.bonds_in_regular_slots() as f64 / b.num_directed() as f64,
            bonds_per_slot: b.num_directed() as f64 / (reg + irr) as f64,
            bond_store_bytes_per_particle: b.heap_bytes() as f64 / b.num_particles() as f64,
            uniform_slot_share: model
                .correction()
                .map_or(0.0, |c| c.weights.uniform_slots().uniform_share()),
            uniform_weight_sets: model
                .correction()
                .map_or(0, |c| c.weights.uniform_slots().distinct()),
        }
    };
    let t = Instant::now();
    model.advance(0.0, steps as f64 * DT)?;
    let loop_seconds = t.elapsed().as_secs_f64();
    let damage = model.damage();
    let positions = model.positions();
    let tip = damage
        .iter()
        .enumerate()
        .filter(|(_, d)| **d > 0.3)
        .map(|(i, _)| positions[3 * i] / A)
        .reduce(f64::max);
    let run = Run {
        particles: model.num_particles(),
        directed_bonds: model.num_directed_bonds(),
        steps,
        loop_seconds,
        broken_bonds: model.broken_bonds() as f64,
        damage_sum: damage.iter().sum(),
        damaged_over_0_3: damage.iter().filter(|d| **d > 0.3).count(),
        crack_tip_sites: tip,
        peak_rss_mb: peak_rss_mb(),
        layout: Some(layout),
    };
    println!("{}", serde_json::to_string(&run)?);
    Ok(())
}

fn ours(n: usize, steps: usize, threads: usize, corr: &str) -> Result<Run> {
    let out = Command::new(std::env::current_exe()?)
        .args([
            "--single",
            "--n",
            &n.to_string(),
            "--steps",
            &steps.to_string(),
            "--correction",
            corr,
        ])
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()?;
    if !out.status.success() {
        bail!("our run n={n}: {}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

fn field<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let at = text.find(key)? + key.len();
    text[at..].split_whitespace().next()
}

/// [`lammps`] on a copy of the runner's directory whose input excludes every pair from the
/// neighbour list before the timed run: no contact forces, the same bonds.
fn lammps_without_contact(script: &str, n: usize, steps: usize) -> Result<Run> {
    let src = std::path::Path::new(script)
        .parent()
        .context("LAMMPS runner has no directory")?;
    let dir =
        std::env::temp_dir().join(format!("continua-lammps-nocontact-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let input = std::fs::read_to_string(src.join("in.lps_plate"))
        .with_context(|| format!("cannot read {}", src.join("in.lps_plate").display()))?;
    let timed = "run             ${nsteps}";
    if !input.contains(timed) {
        bail!("in.lps_plate has no `{timed}` line to put the exclusion before");
    }
    let patched = input.replacen(
        timed,
        &format!("neigh_modify    exclude type 1 1\n{timed}"),
        1,
    );
    std::fs::write(dir.join("in.lps_plate"), patched)?;
    let runner = dir.join("run.sh");
    std::fs::copy(script, &runner).with_context(|| format!("cannot copy {script}"))?;
    let run = lammps(&runner.to_string_lossy(), n, steps, 1);
    std::fs::remove_dir_all(&dir).ok();
    run
}

fn lammps(script: &str, n: usize, steps: usize, ranks: usize) -> Result<Run> {
    let out = Command::new("bash")
        .arg(script)
        .args([n.to_string(), steps.to_string(), ranks.to_string()])
        .output()
        .with_context(|| format!("cannot run {script}"))?;
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    if !out.status.success() {
        bail!("LAMMPS n={n} failed:\n{text}");
    }
    let log = text
        .lines()
        .find_map(|l| l.strip_prefix("log: "))
        .context("no log path in the LAMMPS output")?;
    let log = std::fs::read_to_string(log.trim())?;
    let num = |t: &str, k: &str| -> Result<f64> {
        field(t, k)
            .with_context(|| format!("`{k}` not in the LAMMPS output"))?
            .trim_start_matches('=')
            .parse::<f64>()
            .with_context(|| format!("`{k}` is not a number"))
    };
    let final_line = log
        .lines()
        .find(|l| l.starts_with("FINAL"))
        .context("no FINAL line")?;
    let loop_line = log
        .lines()
        .rev()
        .find(|l| l.starts_with("Loop time of"))
        .context("no loop time")?;
    let damaged = num(final_line, "n_damage_gt_0.3")? as usize;
    Ok(Run {
        particles: num(final_line, "natoms")? as usize,
        directed_bonds: num(final_line, "bonds_directed")? as u64,
        steps,
        loop_seconds: num(loop_line, "Loop time of")?,
        broken_bonds: num(final_line, "broken_bonds")?,
        damage_sum: num(final_line, "damage_sum")?,
        damaged_over_0_3: damaged,
        crack_tip_sites: Some(num(final_line, "crack_tip_x_sites")?).filter(|_| damaged > 0),
        peak_rss_mb: num(&text, "peak_rss_kB")? / 1024.0,
        layout: None,
    })
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.single {
        return single(args.n, args.steps, &args.correction);
    }
    for c in &args.corrections {
        correction(c)?;
    }
    let mut table = String::new();
    writeln!(table, "| n | particles | directed bonds | steps | code | threads/ranks | loop s | bond-updates/s | per core | speedup 2 vs 1 | peak B/particle | broken bonds | damage sum | sites d>0.3 | crack tip (sites) |")?;
    writeln!(
        table,
        "|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    )?;
    let mut ratios = Vec::new();
    let mut layouts = Vec::new();
    for case in &args.cases {
        let (n, steps) = case
            .split_once(':')
            .and_then(|(n, s)| Some((n.parse::<usize>().ok()?, s.parse::<usize>().ok()?)))
            .with_context(|| format!("case `{case}` is not n:steps"))?;
        let mut rows: Vec<(String, usize, Run)> = Vec::new();
        for corr in &args.corrections {
            for threads in [1, 2] {
                eprintln!("ours ({corr}) n={n} steps={steps} threads={threads} ...");
                rows.push((
                    format!("continua ({corr})"),
                    threads,
                    ours(n, steps, threads, corr)?,
                ));
            }
        }
        if !args.lammps.is_empty() {
            for ranks in [1, 2] {
                eprintln!("LAMMPS n={n} steps={steps} ranks={ranks} ...");
                rows.push((
                    "LAMMPS".into(),
                    ranks,
                    lammps(&args.lammps, n, steps, ranks)?,
                ));
            }
            eprintln!("LAMMPS without contact forces n={n} steps={steps} ranks=1 ...");
            rows.push((
                "LAMMPS no contact".into(),
                1,
                lammps_without_contact(&args.lammps, n, steps)?,
            ));
        }
        let per_core = |code: &str, t: usize| {
            rows.iter()
                .find(|(c, th, _)| c == code && *th == t)
                .map(|(_, th, r)| r.bond_updates_per_second() / *th as f64)
        };
        if let Some(mut l) = rows.iter().find_map(|(_, _, r)| r.layout) {
            // The uniform slots exist only in the corrected runs.
            l.uniform_slot_share = rows
                .iter()
                .filter_map(|(_, _, r)| r.layout)
                .map(|r| r.uniform_slot_share)
                .fold(0.0, f64::max);
            l.uniform_weight_sets = rows
                .iter()
                .filter_map(|(_, _, r)| r.layout)
                .map(|r| r.uniform_weight_sets)
                .max()
                .unwrap_or(0);
            layouts.push((n, l));
        }
        for corr in &args.corrections {
            if let (Some(o), Some(l), Some(lc)) = (
                per_core(&format!("continua ({corr})"), 1),
                per_core("LAMMPS", 1),
                per_core("LAMMPS no contact", 1),
            ) {
                ratios.push((n, corr.clone(), o / l, o / lc));
            }
        }
        for (code, t, r) in &rows {
            let speedup = if *t == 2 {
                rows.iter()
                    .find(|(c, th, _)| c == code && *th == 1)
                    .map(|(_, _, r1)| format!("{:.2}", r1.loop_seconds / r.loop_seconds))
                    .unwrap_or_default()
            } else {
                String::new()
            };
            writeln!(
                table,
                "| {n} | {} | {} | {} | {code} | {t} | {:.3} | {:.3e} | {:.3e} | {speedup} | {:.0} | {:.0} | {:.2} | {} | {} |",
                r.particles,
                r.directed_bonds,
                r.steps,
                r.loop_seconds,
                r.bond_updates_per_second(),
                r.bond_updates_per_second() / *t as f64,
                r.bytes_per_particle(),
                r.broken_bonds,
                r.damage_sum,
                r.damaged_over_0_3,
                r.crack_tip_sites.map_or("-".to_string(), |x| format!("{x:.1}"))
            )?;
        }
    }
    println!("{table}");
    for (n, l) in layouts {
        println!(
            "n={n}: {:.1} % of our bonds in regular slots, {:.2} bonds per slot, bond store {:.0} B/particle, {:.1} % of the regular slots uniform under the correction ({} weight sets)",
            100.0 * l.regular_share,
            l.bonds_per_slot,
            l.bond_store_bytes_per_particle,
            100.0 * l.uniform_slot_share,
            l.uniform_weight_sets
        );
    }
    for (n, corr, r, rc) in ratios {
        println!("n={n}: continua ({corr}) / LAMMPS bond-updates per second per core (1 thread vs 1 rank) = {r:.2}x ({rc:.2}x against LAMMPS without its contact forces)");
    }
    Ok(())
}
