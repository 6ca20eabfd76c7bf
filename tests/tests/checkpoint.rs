//! Cross-process tests of the server contract, with this test as the orchestrator: it
//! creates the services of a run, starts the real `flow-server` / `solid-server`, and
//! drives Setup / Step / Commit / Snapshot / Restore over the real protocol. Every test
//! uses its own run id.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use proto::channel::{
    create_node, ControlLink, Expect, FieldChannel, FieldReader, FieldWriter, GeometryChannel,
    Stamp, Svc,
};
use proto::{
    codec, Checkpoint, FieldId, Geometry, RestoreFrom, Role, ServiceNames, Setup, StepCommand,
    ToOrchestrator, ToServer, CAPABILITY_CHECKPOINT,
};

const TICK: f64 = 1.0e-9;
const TICKS_PER_WINDOW: u64 = 50_000;
const LIMIT: Duration = Duration::from_secs(60);

fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo build --release` first",
        path.display()
    );
    path
}

fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

/// The example's table of `role`, as TOML text.
fn example_table(role: Role) -> String {
    let path = configs_dir().join("caprock_tension.toml");
    let root: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    toml::to_string(root[role.key()].as_table().unwrap()).unwrap()
}

/// A server process driven by this test.
struct Driven {
    role: Role,
    node: iceoryx2::node::Node<Svc>,
    link: ControlLink,
    child: Child,
    /// Made once the geometry tells its length.
    input: Option<FieldWriter>,
    input_len: usize,
    outputs: Vec<FieldReader>,
}

impl Drop for Driven {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Driven {
    fn receive(&mut self, what: &str) -> ToOrchestrator {
        let start = Instant::now();
        loop {
            if let Some(raw) = self.link.rx.try_recv().unwrap() {
                let msg: ToOrchestrator =
                    codec::decode(&raw.bytes, raw.header.protocol_version).unwrap();
                if let ToOrchestrator::Error(e) = &msg {
                    panic!("{} failed while {what}: {}", self.role, e.message);
                }
                return msg;
            }
            if let Some(status) = self.child.try_wait().unwrap() {
                panic!("{} exited ({status}) while {what}", self.role);
            }
            assert!(
                start.elapsed() < LIMIT,
                "{} did not answer while {what}",
                self.role
            );
            self.link.rx.wait(Duration::from_millis(50)).unwrap();
        }
    }

    fn send(&mut self, msg: &ToServer) {
        self.link.tx.send(msg).unwrap();
    }

    /// Starts the server and sets it up on the example's table.
    fn start(role: Role, test: &str) -> (Driven, Geometry) {
        let run_id = format!("test-{test}-{}", std::process::id());
        let names = ServiceNames::new(&run_id).unwrap();
        let node = create_node("test-driver").unwrap();
        let link = ControlLink::create_for_orchestrator(&node, &names, role).unwrap();
        let fields: Vec<(FieldId, FieldChannel)> = FieldId::ALL
            .into_iter()
            .map(|id| (id, FieldChannel::create(&node, &names, id).unwrap()))
            .collect();
        let channel = |id: FieldId| &fields.iter().find(|(f, _)| *f == id).unwrap().1;
        let geometry = GeometryChannel::create(&node, &names, role)
            .unwrap()
            .subscriber()
            .unwrap();
        let (input_id, output_ids) = match role {
            Role::Flow => (FieldId::DamageOnCells, vec![FieldId::Pressure]),
            Role::Solid => (
                FieldId::PressureOnParticles,
                vec![FieldId::Damage, FieldId::Displacement],
            ),
        };
        let outputs = output_ids
            .iter()
            .map(|id| channel(*id).reader().unwrap())
            .collect();
        let child = Command::new(bin(role.process_name()))
            .args(["serve", "--run-id", &run_id])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .spawn()
            .unwrap();
        let mut d = Driven {
            role,
            node,
            link,
            child,
            input: None,
            input_len: 0,
            outputs,
        };
        let ToOrchestrator::Hello(hello) = d.receive("starting") else {
            panic!("no hello");
        };
        assert!(
            hello
                .capabilities
                .iter()
                .any(|c| c == CAPABILITY_CHECKPOINT),
            "{hello:?}"
        );
        d.send(&ToServer::Setup(Setup {
            run_id: run_id.clone(),
            config_toml: example_table(role),
            config_file: "caprock_tension.toml".into(),
            base_dir: configs_dir().display().to_string(),
            tick_seconds: TICK,
            fed: vec![input_id],
        }));
        let ToOrchestrator::Discretized = d.receive("setting up") else {
            panic!("no geometry announced");
        };
        let ToOrchestrator::Ready(_) = d.receive("setting up") else {
            panic!("not ready");
        };
        let g = geometry.receive(LIMIT).unwrap().expect("no geometry");
        d.input_len = match &g {
            Geometry::Mesh(m) => m.blocks[0].cells.len() / m.blocks[0].kind.nodes_per_cell(),
            Geometry::Particles(p) => p.volumes.len(),
        };
        d.input = Some(channel(input_id).writer(d.input_len, 1).unwrap());
        let _ = &d.node;
        (d, g)
    }

    /// The output fields of `window` (iteration 0), as bits.
    fn outputs(&self, window: u64) -> Vec<Vec<u64>> {
        self.outputs
            .iter()
            .map(|r| {
                let s = r
                    .read(Expect {
                        window,
                        iteration: 0,
                        len: None,
                    })
                    .unwrap();
                s.payload().iter().map(|v| v.to_bits()).collect()
            })
            .collect()
    }

    /// Steps `window` with an input that changes from window to window; returns the QoIs
    /// and output fields as bits.
    fn step(&mut self, window: u64) -> (Vec<u64>, Vec<Vec<u64>>) {
        let start_tick = (window - 1) * TICKS_PER_WINDOW;
        let stamp = Stamp {
            window,
            iteration: 0,
            tick: start_tick,
            time: start_tick as f64 * TICK,
        };
        let n = self.input_len;
        let w = window as f64;
        let input = self.input.as_ref().expect("set up");
        match self.role {
            // damage spreading over the cells, window by window
            Role::Flow => input.publish_from_fn(stamp, n, |c| {
                if c < n * window as usize / 8 {
                    0.1 * w
                } else {
                    0.0
                }
            }),
            // a pore pressure rising by 1 MPa per window
            Role::Solid => input.publish_from_fn(stamp, n, |_| 1.0e6 * w),
        }
        .unwrap();
        self.send(&ToServer::Step(StepCommand {
            window,
            iteration: 0,
            start_tick,
            end_tick: start_tick + TICKS_PER_WINDOW,
        }));
        let ToOrchestrator::StepDone(r) = self.receive(&format!("stepping window {window}")) else {
            panic!("no StepDone");
        };
        assert_eq!(r.window, window);
        (
            r.qois.iter().map(|q| q.value.to_bits()).collect(),
            self.outputs(window),
        )
    }

    fn steps(&mut self, windows: std::ops::RangeInclusive<u64>) -> Vec<(Vec<u64>, Vec<Vec<u64>>)> {
        windows.map(|w| self.step(w)).collect()
    }
}

fn snapshot_restore_replays_bit_for_bit(role: Role) {
    let (mut d, _) = Driven::start(role, &format!("checkpoint-{}", role.key()));
    // (a read takes the sample: keep the fields of window 2 as step 2 returned them)
    let after_two = d.steps(1..=2).pop().unwrap().1;
    d.send(&ToServer::Commit);
    assert!(matches!(
        d.receive("committing"),
        ToOrchestrator::Committed { window: 2 }
    ));
    d.send(&ToServer::Snapshot);
    let ToOrchestrator::Snapshot(checkpoint) = d.receive("snapshotting") else {
        panic!("no snapshot");
    };
    assert_eq!(
        (checkpoint.window, checkpoint.end_tick),
        (2, 2 * TICKS_PER_WINDOW)
    );
    assert_eq!(checkpoint.server, role.process_name());
    let first = d.steps(3..=5);

    // back to the committed (in-memory) state: the fields of window 2 are republished
    d.send(&ToServer::Restore(RestoreFrom::Committed));
    assert!(matches!(
        d.receive("restoring"),
        ToOrchestrator::Restored { window: 2 }
    ));
    assert_eq!(
        d.outputs(2),
        after_two,
        "{role}: the restored fields differ"
    );
    let again = d.steps(3..=5);
    assert_eq!(
        first, again,
        "{role}: windows 3-5 after Restore(Committed) differ"
    );

    // and from the bytes a Snapshot sent (a restart)
    d.send(&ToServer::Restore(RestoreFrom::Checkpoint(
        checkpoint.clone(),
    )));
    assert!(matches!(
        d.receive("restoring"),
        ToOrchestrator::Restored { window: 2 }
    ));
    let restarted = d.steps(3..=5);
    assert_eq!(
        first, restarted,
        "{role}: windows 3-5 after a restart differ"
    );
    assert_ne!(
        first[0], first[2],
        "{role}: the windows do not evolve, the test proves nothing"
    );

    // a checkpoint of the other server is refused, naming both
    d.send(&ToServer::Restore(RestoreFrom::Checkpoint(Checkpoint {
        server: "another-server".into(),
        ..checkpoint
    })));
    let start = Instant::now();
    loop {
        if let Some(raw) = d.link.rx.try_recv().unwrap() {
            let msg: ToOrchestrator =
                codec::decode(&raw.bytes, raw.header.protocol_version).unwrap();
            let ToOrchestrator::Error(e) = msg else {
                panic!("a foreign checkpoint was accepted: {msg:?}");
            };
            assert!(e.message.contains("another-server"), "{}", e.message);
            break;
        }
        assert!(start.elapsed() < LIMIT);
        d.link.rx.wait(Duration::from_millis(50)).unwrap();
    }
}

#[test]
fn flow_server_snapshot_restore_over_the_protocol_is_bit_identical() {
    snapshot_restore_replays_bit_for_bit(Role::Flow);
}

#[test]
fn solid_server_snapshot_restore_over_the_protocol_is_bit_identical() {
    snapshot_restore_replays_bit_for_bit(Role::Solid);
}
