//! `record-bench`: the cost of recording one record, at several record sizes, beside
//! what `dd` writes on the same disk.
//!
//! For each size a synthetic 2-D run is built: a quad mesh (flow: `pressure` on the
//! nodes, `permeability` and the 2-component `darcy_velocity` on the cells) and a
//! square particle lattice (solid: 2-component `displacement` and `velocity`, `damage`
//! and `dilatation` on the particles), sized so that the two records hold about the
//! requested number of f64 values together, half each. Then, per record:
//!
//! * (a) IPC: what the processes do to a record on its way to the recorder —
//!   `proto::codec::encode` of both servers' [`ServerRecord`]s (done by the servers) and
//!   `proto::codec::decode` of both (done by the recorder). The copy of the encoded
//!   bytes into the shared-memory sample is one `memcpy`; it is measured separately
//!   (a copy into a preallocated buffer) and is not part of (a).
//! * (b) file: [`FieldsFile::write_record`] (which ends with an `H5Fflush`: the data is
//!   in the page cache, not necessarily on the disk) and [`FieldsFile::write_xdmf`]
//!   (which rewrites the whole XDMF, one grid per record so far).
//!
//! Payload MB are values × 8 / 1e6. The file holds more: 2-component vectors are padded
//! to 3 on disk (the "file MB" column is the growth of `fields.h5` per record). Then
//! `dd if=/dev/zero of=DIR/dd.bin bs=1M count=256` runs twice, plain (page cache, like
//! the HDF5 flush) and with `conv=fdatasync` (to the disk). Every file is removed
//! afterwards.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use proto::{
    BoundaryFacets, CellBlock, CellKind, Geometry, Location, MeshGeometry, ParticleGeometry,
    QoiColumn, QoiRow, RecordField, Role, RunInfo, RunRecord, ServerRecord, PROTOCOL_VERSION,
};
use recorder::FieldsFile;

#[derive(Parser)]
#[command(about = "The cost of recording per record (IPC encode/decode, HDF5 + XDMF) vs dd")]
struct Args {
    /// Directory to write in (a temporary directory is made inside it and removed);
    /// default: target/ of the workspace.
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Records written per size.
    #[arg(long, default_value_t = 20)]
    records: usize,
    /// Total f64 values per record (flow + solid), one case each.
    #[arg(long, value_delimiter = ',', default_value = "10000,100000,1000000")]
    values: Vec<usize>,
}

/// Deterministic, non-constant values (the bytes do not matter to HDF5 without
/// compression, but they keep the encoder honest).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.next()).collect()
    }
}

struct Case {
    mesh: MeshGeometry,
    particles: ParticleGeometry,
    flow: ServerRecord,
    solid: ServerRecord,
}

impl Case {
    /// Flow gets about `values / 2` (nodes + 3 per cell ≈ 4 per cell), solid the rest
    /// (6 per particle).
    fn new(values: usize) -> Self {
        let n = ((values as f64 / 8.0).sqrt().round() as usize).max(1);
        let m = ((values as f64 / 12.0).sqrt().round() as usize).max(1);
        let mut rng = Lcg(values as u64);

        let mut points = Vec::with_capacity((n + 1) * (n + 1) * 2);
        for j in 0..=n {
            for i in 0..=n {
                points.push(i as f64 / n as f64);
                points.push(j as f64 / n as f64);
            }
        }
        let node = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut cells = Vec::with_capacity(n * n * 4);
        for j in 0..n {
            for i in 0..n {
                cells.extend([
                    node(i, j),
                    node(i + 1, j),
                    node(i + 1, j + 1),
                    node(i, j + 1),
                ]);
            }
        }
        let bottom: Vec<u32> = (0..n).flat_map(|i| [node(i, 0), node(i + 1, 0)]).collect();
        let top: Vec<u32> = (0..n)
            .rev()
            .flat_map(|i| [node(i + 1, n), node(i, n)])
            .collect();
        let mesh = MeshGeometry {
            dim: 2,
            points,
            blocks: vec![CellBlock {
                kind: CellKind::Quad4,
                cells,
                regions: vec![0; n * n],
            }],
            region_names: vec!["rock".into()],
            boundaries: vec![
                BoundaryFacets {
                    tag: "bottom".into(),
                    facets: bottom,
                },
                BoundaryFacets {
                    tag: "top".into(),
                    facets: top,
                },
            ],
        };
        let nodes = (n + 1) * (n + 1);
        let n_cells = n * n;

        let np = m * m;
        let h = 1.0 / m as f64;
        let positions = (0..np)
            .flat_map(|k| [((k % m) as f64 + 0.5) * h, ((k / m) as f64 + 0.5) * h])
            .collect();
        let particles = ParticleGeometry {
            dim: 2,
            positions,
            volumes: vec![h * h; np],
            block_ids: vec![0; np],
            block_names: vec!["caprock".into()],
        };

        let flow = ServerRecord {
            window: 0,
            tick: 0,
            time: 0.0,
            fields: vec![
                RecordField::scalar("pressure", "Pa", Location::Nodes, rng.vec(nodes)),
                RecordField::scalar("permeability", "m^2", Location::Cells, rng.vec(n_cells)),
                RecordField::vector(
                    "darcy_velocity",
                    "m/s",
                    Location::Cells,
                    2,
                    rng.vec(2 * n_cells),
                ),
            ],
        };
        let solid = ServerRecord {
            window: 0,
            tick: 0,
            time: 0.0,
            fields: vec![
                RecordField::vector("displacement", "m", Location::Particles, 2, rng.vec(2 * np)),
                RecordField::vector("velocity", "m/s", Location::Particles, 2, rng.vec(2 * np)),
                RecordField::scalar("damage", "-", Location::Particles, rng.vec(np)),
                RecordField::scalar("dilatation", "-", Location::Particles, rng.vec(np)),
            ],
        };
        Self {
            mesh,
            particles,
            flow,
            solid,
        }
    }

    fn values(rec: &ServerRecord) -> usize {
        rec.fields.iter().map(|f| f.values.len()).sum()
    }
}

fn info(records: usize) -> RunInfo {
    RunInfo {
        run_id: "record-bench".into(),
        config_file: "record-bench.toml".into(),
        config_text: "# synthetic\n".into(),
        roles: proto::Role::ALL.to_vec(),
        flow_build_id: "record-bench".into(),
        solid_build_id: "record-bench".into(),
        orchestrator_build_id: "record-bench".into(),
        tick_seconds: 1e-9,
        record_every: 1,
        checkpoint_every: 0,
        windows_planned: records as u64,
    }
}

fn qoi_columns() -> Vec<QoiColumn> {
    ["flow.flux_top", "flow.p_center", "solid.broken_bonds"]
        .into_iter()
        .map(|name| QoiColumn {
            name: name.into(),
            unit: "-".into(),
        })
        .collect()
}

/// Per-record timings, s.
#[derive(Default)]
struct Times {
    ipc: Vec<f64>,
    encode: Vec<f64>,
    decode: Vec<f64>,
    copy: Vec<f64>,
    xdmf: Vec<f64>,
    file: Vec<f64>,
    total: Vec<f64>,
    file_growth: Vec<u64>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

fn sync() {
    // Start every measurement with no dirty pages of the earlier one left to write back.
    let _ = Command::new("sync").status();
}

fn run_case(dir: &Path, case: &Case, records: usize) -> Result<Times> {
    let h5 = dir.join(recorder::FIELDS_H5);
    let xdmf = dir.join(recorder::FIELDS_XDMF);
    let mut f = FieldsFile::create(&h5, &info(records))?;
    f.write_geometry(Role::Flow, &Geometry::Mesh(case.mesh.clone()))?;
    f.write_geometry(Role::Solid, &Geometry::Particles(case.particles.clone()))?;
    sync();
    let mut t = Times::default();
    let mut shm = Vec::<u8>::new();
    let mut size = std::fs::metadata(&h5)?.len();
    for k in 0..records {
        let window = k as u64 + 1;
        let stamp = |r: &ServerRecord| ServerRecord {
            window,
            tick: window * 50_000,
            time: window as f64 * 5e-5,
            fields: r.fields.clone(),
        };
        let (flow, solid) = (stamp(&case.flow), stamp(&case.solid));
        let run = RunRecord {
            window,
            tick: window * 50_000,
            time: window as f64 * 5e-5,
            info: info(records),
            qoi_columns: qoi_columns(),
            qoi_rows: vec![QoiRow {
                window,
                time: window as f64 * 5e-5,
                values: vec![1e-9 * window as f64, 1e6, window as f64],
            }],
            flow_record: true,
            solid_record: true,
            checkpoint: None,
            last: k + 1 == records,
        };

        // (a) the servers encode, the recorder decodes.
        let t0 = Instant::now();
        let flow_bytes = proto::codec::encode(&flow)?;
        let solid_bytes = proto::codec::encode(&solid)?;
        let encode = t0.elapsed().as_secs_f64();
        let flow_back: ServerRecord = proto::codec::decode(&flow_bytes, PROTOCOL_VERSION)?;
        let solid_back: ServerRecord = proto::codec::decode(&solid_bytes, PROTOCOL_VERSION)?;
        let ipc = t0.elapsed().as_secs_f64();

        // The shared-memory sample: one copy of each encoded record.
        shm.resize(flow_bytes.len().max(solid_bytes.len()), 0);
        let t0 = Instant::now();
        shm[..flow_bytes.len()].copy_from_slice(&flow_bytes);
        std::hint::black_box(&shm);
        shm[..solid_bytes.len()].copy_from_slice(&solid_bytes);
        std::hint::black_box(&shm);
        let copy = t0.elapsed().as_secs_f64();
        if k == 0 && (flow_back != flow || solid_back != solid) {
            bail!("the decoded records differ from the encoded ones");
        }

        // (b) the recorder writes and flushes the record, then rewrites the XDMF.
        let t0 = Instant::now();
        f.write_record(&run, Some(&flow_back), Some(&solid_back))?;
        let t1 = Instant::now();
        f.write_xdmf(&xdmf)?;
        let file = t0.elapsed().as_secs_f64();
        let xdmf_s = t1.elapsed().as_secs_f64();

        let now = std::fs::metadata(&h5)?.len();
        t.file_growth.push(now - size);
        size = now;
        t.ipc.push(ipc);
        t.encode.push(encode);
        t.decode.push(ipc - encode);
        t.copy.push(copy);
        t.xdmf.push(xdmf_s);
        t.file.push(file);
        t.total.push(ipc + file);
    }
    f.close()?;
    std::fs::remove_file(&h5).with_context(|| format!("removing {}", h5.display()))?;
    std::fs::remove_file(&xdmf).with_context(|| format!("removing {}", xdmf.display()))?;
    Ok(t)
}

/// Runs dd into `dir/dd.bin` and returns its MB/s (bytes / seconds / 1e6, from dd's
/// summary line on stderr).
fn dd(dir: &Path, fdatasync: bool) -> Result<f64> {
    let out_file = dir.join("dd.bin");
    sync();
    let mut cmd = Command::new("dd");
    cmd.env("LC_ALL", "C")
        .arg("if=/dev/zero")
        .arg(format!("of={}", out_file.display()))
        .args(["bs=1M", "count=256"]);
    if fdatasync {
        cmd.arg("conv=fdatasync");
    }
    let out = cmd.output().context("running dd")?;
    let _ = std::fs::remove_file(&out_file);
    let err = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        bail!("dd failed: {err}");
    }
    // "268435456 bytes (268 MB, 256 MiB) copied, 0.123 s, 2.2 GB/s"
    let line = err
        .lines()
        .find(|l| l.contains(" copied, "))
        .with_context(|| format!("no summary line in dd's output: {err}"))?;
    let bytes: f64 = line
        .split_whitespace()
        .next()
        .and_then(|b| b.parse().ok())
        .with_context(|| format!("no byte count in {line:?}"))?;
    let seconds: f64 = line
        .split(", ")
        .find(|p| p.ends_with(" s"))
        .and_then(|p| p.trim_end_matches(" s").trim().parse().ok())
        .with_context(|| format!("no seconds in {line:?}"))?;
    Ok(bytes / seconds / 1e6)
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.records == 0 {
        bail!("--records must be at least 1");
    }
    let parent = match &args.dir {
        Some(d) => d.clone(),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"),
    };
    std::fs::create_dir_all(&parent).with_context(|| format!("creating {}", parent.display()))?;
    let parent = parent.canonicalize().unwrap_or(parent);
    let tmp = tempfile::Builder::new()
        .prefix("record-bench-")
        .tempdir_in(&parent)
        .with_context(|| format!("making a temporary directory in {}", parent.display()))?;
    let dir = tmp.path();
    eprintln!("writing in {}", dir.display());

    struct Row {
        flow_values: usize,
        solid_values: usize,
        t: Times,
    }
    let mut rows = Vec::new();
    for &v in &args.values {
        let case = Case::new(v);
        let (fv, sv) = (Case::values(&case.flow), Case::values(&case.solid));
        eprintln!(
            "{v} values: flow {fv} ({} nodes), solid {sv} ({} particles), {} records ...",
            case.mesh.points.len() / 2,
            case.particles.volumes.len(),
            args.records
        );
        let t = run_case(dir, &case, args.records)?;
        rows.push(Row {
            flow_values: fv,
            solid_values: sv,
            t,
        });
    }
    eprintln!("dd (page cache) ...");
    let dd_cache = dd(dir, false)?;
    eprintln!("dd conv=fdatasync ...");
    let dd_sync = dd(dir, true)?;

    let ms = |s: f64| format!("{:.2}", s * 1e3);
    let mut table = String::new();
    writeln!(
        table,
        "| values/record (flow + solid) | MB/record | file MB/record | (a) IPC median ms | (a) max ms | (a) encode / decode median ms | shm copy median ms | (b) write+flush+xdmf median ms | (b) max ms | (b) of which xdmf median ms | total median ms | total max ms | (b) MB/s | total MB/s | (b) / dd cache | (b) / dd fdatasync | total / dd cache | total / dd fdatasync |"
    )?;
    writeln!(
        table,
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|"
    )?;
    for r in &rows {
        let values = r.flow_values + r.solid_values;
        let mb = values as f64 * 8.0 / 1e6;
        let growth = median(
            &r.t.file_growth
                .iter()
                .map(|&b| b as f64 / 1e6)
                .collect::<Vec<_>>(),
        );
        let file_mbs = mb / median(&r.t.file);
        let total_mbs = mb / median(&r.t.total);
        writeln!(
            table,
            "| {values} ({} + {}) | {mb:.3} | {growth:.3} | {} | {} | {} / {} | {} | {} | {} | {} | {} | {} | {file_mbs:.0} | {total_mbs:.0} | {:.2} | {:.2} | {:.2} | {:.2} |",
            r.flow_values,
            r.solid_values,
            ms(median(&r.t.ipc)),
            ms(max(&r.t.ipc)),
            ms(median(&r.t.encode)),
            ms(median(&r.t.decode)),
            ms(median(&r.t.copy)),
            ms(median(&r.t.file)),
            ms(max(&r.t.file)),
            ms(median(&r.t.xdmf)),
            ms(median(&r.t.total)),
            ms(max(&r.t.total)),
            file_mbs / dd_cache,
            file_mbs / dd_sync,
            total_mbs / dd_cache,
            total_mbs / dd_sync,
        )?;
    }
    writeln!(
        table,
        "| dd bs=1M count=256 (page cache) | 268.435 | | | | | | | | | | | {dd_cache:.0} | | | | | |"
    )?;
    writeln!(
        table,
        "| dd bs=1M count=256 conv=fdatasync | 268.435 | | | | | | | | | | | {dd_sync:.0} | | | | | |"
    )?;
    println!("{table}");
    println!(
        "{} records per size in {}. MB = values x 8 / 1e6 (file MB: growth of fields.h5 per record; 2-component vectors are padded to 3 on disk). \
         (a) = codec::encode + codec::decode of both servers' records; the shared-memory copy (shm copy column, a memcpy of the encoded bytes) is not in (a) or the total. \
         (b) = FieldsFile::write_record (ends with H5Fflush: page cache, no fsync) + write_xdmf (rewrites the whole XDMF). \
         MB/s use the medians.",
        args.records,
        parent.display()
    );
    drop(tmp);
    Ok(())
}
