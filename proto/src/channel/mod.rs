//! iceoryx2 plumbing shared by the orchestrator and the servers.
//!
//! The orchestrator *creates* every service of a run (a name collision then
//! surfaces as an error instead of silent sharing); servers only *open* them.
//! Every wait here is bounded: callers keep their own deadlines, because a
//! listener may wake without an event (notes/iceoryx2.md, B3).

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use serde::Serialize;

use crate::names::run_id_hash;
use crate::{codec, ipc_err, ControlHeader, FieldHeader, FieldId, ProtoError, Role, ServiceNames};

mod geometry;
mod record;
#[cfg(test)]
mod tests;

pub use geometry::{GeometryChannel, GeometryPublisher, GeometryReader};
pub use record::{
    RecordChannel, RecordReader, RecordSource, RecordWriter, StatusChannel, StatusReceiver,
    StatusSender, RECORD_BUFFER,
};

/// The iceoryx2 service flavour of every continua channel (inter-process, single-threaded ports).
pub type Svc = ipc::Service;

/// A received field sample; the payload points into the publisher's shared memory.
pub type FieldSample = Sample<Svc, [f64], FieldHeader>;

/// Initial size of a control message loan; larger messages (geometry) grow the segment.
const CONTROL_INITIAL_BYTES: usize = 64 * 1024;
/// Control messages a receiver may hold unread.
const CONTROL_BUFFER: usize = 4;
/// Field subscribers per field: the consumer and two more (monitors or late test probes;
/// recorders read the record services). Each one costs a slice of shared memory per field.
const FIELD_MAX_SUBSCRIBERS: usize = 3;

/// Creates the process's iceoryx2 node. Creating a node also removes the stale
/// resources of dead nodes (a killed earlier run), so they never block a new run.
pub fn create_node(name: &str) -> Result<Node<Svc>, ProtoError> {
    let node_name = NodeName::new(name).map_err(|e| ipc_err("node name", name, e))?;
    NodeBuilder::new()
        .name(&node_name)
        .create::<Svc>()
        .map_err(|e| ipc_err("node creation", name, e))
}

/// Whether a node named `name` (e.g. [`ServiceNames::orchestrator_node`]) is alive.
pub fn node_alive(name: &str) -> Result<bool, ProtoError> {
    use iceoryx2::node::NodeView;
    let mut alive = false;
    Node::<Svc>::list(iceoryx2::config::Config::global_config(), |state| {
        if let NodeState::Alive(view) = state {
            if view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == name)
            {
                alive = true;
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ipc_err("node list", name, e))?;
    Ok(alive)
}

/// Silences iceoryx2's own logging below `Error` unless `IOX2_LOG_LEVEL` says otherwise.
pub fn quiet_iceoryx_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// `builder.create()` (the orchestrator) or `builder.open()` (everyone else), with the
/// error naming the service.
macro_rules! create_or_open {
    ($builder:expr, $create:expr, $name:expr) => {
        if $create {
            $builder
                .create()
                .map_err(|e| $crate::ipc_err("create", $name, e))
        } else {
            $builder
                .open()
                .map_err(|e| $crate::ipc_err("open", $name, e))
        }
    };
}
use create_or_open;

fn service_name(name: &str) -> Result<ServiceName, ProtoError> {
    ServiceName::new(name).map_err(|e| ipc_err("service name", name, e))
}

/// Sends control messages of one direction.
pub struct ControlSender {
    publisher: Publisher<Svc, [u8], ControlHeader>,
    notifier: Notifier<Svc>,
    announced_version: u32,
    sequence: u64,
    service: String,
}

impl ControlSender {
    /// Encodes and publishes `msg`, then raises the event.
    pub fn send<T: Serialize>(&mut self, msg: &T) -> Result<(), ProtoError> {
        let bytes = codec::encode(msg)?;
        let mut sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(|e| ipc_err("loan", &self.service, e))?;
        *sample.user_header_mut() = ControlHeader {
            protocol_version: self.announced_version,
            _reserved: 0,
            sequence: self.sequence,
        };
        let sample = sample.write_from_slice(&bytes);
        sample
            .send()
            .map_err(|e| ipc_err("send", &self.service, e))?;
        self.sequence += 1;
        self.notifier
            .notify()
            .map_err(|e| ipc_err("notify", &self.service, e))?;
        Ok(())
    }
}

/// A control message as received, before decoding: the header tells the
/// protocol version the peer speaks.
#[derive(Debug, Clone)]
pub struct RawControl {
    pub header: ControlHeader,
    pub bytes: Vec<u8>,
}

/// Receives control messages of one direction.
pub struct ControlReceiver {
    subscriber: Subscriber<Svc, [u8], ControlHeader>,
    listener: Listener<Svc>,
    service: String,
}

impl ControlReceiver {
    /// The next message, if one is there.
    pub fn try_recv(&self) -> Result<Option<RawControl>, ProtoError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| ipc_err("receive", &self.service, e))?;
        Ok(sample.map(|s| RawControl {
            header: *s.user_header(),
            bytes: s.payload().to_vec(),
        }))
    }

    /// Blocks until an event arrives or `timeout` passes. It may return early
    /// without a message: always re-check with [`Self::try_recv`].
    pub fn wait(&self, timeout: Duration) -> Result<(), ProtoError> {
        self.listener
            .timed_wait(|_| {}, timeout)
            .map(|_| ())
            .map_err(|e| ipc_err("wait", &self.service, e))
    }
}

/// Both directions of one server's control link, as seen from one side.
pub struct ControlLink {
    pub tx: ControlSender,
    pub rx: ControlReceiver,
}

struct Direction {
    data: String,
    event: String,
}

fn directions(names: &ServiceNames, role: Role) -> (Direction, Direction) {
    (
        Direction {
            data: names.command(role),
            event: names.command_event(role),
        },
        Direction {
            data: names.reply(role),
            event: names.reply_event(role),
        },
    )
}

fn control_service(
    node: &Node<Svc>,
    name: &str,
    create: bool,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], ControlHeader>,
    ProtoError,
> {
    let builder = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .user_header::<ControlHeader>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(CONTROL_BUFFER)
        .subscriber_max_borrowed_samples(1)
        .history_size(0)
        .enable_safe_overflow(false);
    create_or_open!(builder, create, name)
}

fn event_service(
    node: &Node<Svc>,
    name: &str,
    create: bool,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, ProtoError> {
    let builder = node
        .service_builder(&service_name(name)?)
        .event()
        .max_notifiers(1)
        .max_listeners(1);
    create_or_open!(builder, create, name)
}

fn sender(
    node: &Node<Svc>,
    dir: &Direction,
    create: bool,
    announced_version: u32,
) -> Result<ControlSender, ProtoError> {
    let data = control_service(node, &dir.data, create)?;
    let event = event_service(node, &dir.event, create)?;
    let publisher = data
        .publisher_builder()
        .initial_max_slice_len(CONTROL_INITIAL_BYTES)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| ipc_err("publisher creation", &dir.data, e))?;
    let notifier = event
        .notifier_builder()
        .create()
        .map_err(|e| ipc_err("notifier creation", &dir.event, e))?;
    Ok(ControlSender {
        publisher,
        notifier,
        announced_version,
        sequence: 0,
        service: dir.data.clone(),
    })
}

fn receiver(
    node: &Node<Svc>,
    dir: &Direction,
    create: bool,
) -> Result<ControlReceiver, ProtoError> {
    let data = control_service(node, &dir.data, create)?;
    let event = event_service(node, &dir.event, create)?;
    let subscriber = data
        .subscriber_builder()
        .create()
        .map_err(|e| ipc_err("subscriber creation", &dir.data, e))?;
    let listener = event
        .listener_builder()
        .create()
        .map_err(|e| ipc_err("listener creation", &dir.event, e))?;
    Ok(ControlReceiver {
        subscriber,
        listener,
        service: dir.data.clone(),
    })
}

impl ControlLink {
    /// The orchestrator's end: creates the four services of `role`'s link.
    pub fn create_for_orchestrator(
        node: &Node<Svc>,
        names: &ServiceNames,
        role: Role,
    ) -> Result<Self, ProtoError> {
        let (command, reply) = directions(names, role);
        Ok(Self {
            tx: sender(node, &command, true, crate::PROTOCOL_VERSION)?,
            rx: receiver(node, &reply, true)?,
        })
    }

    /// A server's end: opens the services the orchestrator created. The server
    /// announces `announced_version` in every header (normally [`crate::PROTOCOL_VERSION`]).
    pub fn open_for_server(
        node: &Node<Svc>,
        names: &ServiceNames,
        role: Role,
        announced_version: u32,
    ) -> Result<Self, ProtoError> {
        let (command, reply) = directions(names, role);
        // Subscribe before publishing anything, so no command can be missed.
        let rx = receiver(node, &command, false)?;
        let tx = sender(node, &reply, false, announced_version)?;
        Ok(Self { tx, rx })
    }
}

/// One field channel (a pub-sub service of `[f64]` with a [`FieldHeader`]).
pub struct FieldChannel {
    factory:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [f64], FieldHeader>,
    id: FieldId,
    run_id_hash: u64,
    service: String,
}

impl FieldChannel {
    fn build(
        node: &Node<Svc>,
        names: &ServiceNames,
        id: FieldId,
        create: bool,
    ) -> Result<Self, ProtoError> {
        let name = names.field(id);
        let builder = node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<[f64]>()
            .user_header::<FieldHeader>()
            .max_publishers(1)
            .max_subscribers(FIELD_MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .history_size(0);
        let factory = create_or_open!(builder, create, &name)?;
        Ok(Self {
            factory,
            id,
            run_id_hash: run_id_hash(names.run_id()),
            service: name,
        })
    }

    /// Creates the channel (orchestrator only).
    pub fn create(node: &Node<Svc>, names: &ServiceNames, id: FieldId) -> Result<Self, ProtoError> {
        Self::build(node, names, id, true)
    }

    /// Opens a channel the orchestrator created.
    pub fn open(node: &Node<Svc>, names: &ServiceNames, id: FieldId) -> Result<Self, ProtoError> {
        Self::build(node, names, id, false)
    }

    /// A writer for fields of up to `max_len` values with `components` values per entity.
    pub fn writer(&self, max_len: usize, components: u32) -> Result<FieldWriter, ProtoError> {
        let publisher = self
            .factory
            .publisher_builder()
            .initial_max_slice_len(max_len.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| ipc_err("publisher creation", &self.service, e))?;
        Ok(FieldWriter {
            publisher,
            id: self.id,
            run_id_hash: self.run_id_hash,
            components,
            max_len,
            service: self.service.clone(),
        })
    }

    pub fn reader(&self) -> Result<FieldReader, ProtoError> {
        let subscriber = self
            .factory
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err("subscriber creation", &self.service, e))?;
        Ok(FieldReader {
            subscriber,
            id: self.id,
            run_id_hash: self.run_id_hash,
            service: self.service.clone(),
        })
    }
}

/// Where a field sample belongs in coupled time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamp {
    pub window: u64,
    pub iteration: u32,
    pub tick: u64,
    pub time: f64,
}

pub struct FieldWriter {
    publisher: Publisher<Svc, [f64], FieldHeader>,
    id: FieldId,
    run_id_hash: u64,
    components: u32,
    max_len: usize,
    service: String,
}

impl FieldWriter {
    /// Publishes `len` values computed by `value(i)`, written straight into shared memory.
    pub fn publish_from_fn(
        &self,
        stamp: Stamp,
        len: usize,
        value: impl FnMut(usize) -> f64,
    ) -> Result<(), ProtoError> {
        if len > self.max_len {
            return Err(ProtoError::FieldTooLong {
                field: self.id.key().to_string(),
                got: len,
                max: self.max_len,
            });
        }
        let mut sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| ipc_err("loan", &self.service, e))?;
        *sample.user_header_mut() = self.header(stamp, len);
        sample
            .write_from_fn(value)
            .send()
            .map_err(|e| ipc_err("send", &self.service, e))?;
        Ok(())
    }

    /// Publishes a copy of `values`.
    pub fn publish(&self, stamp: Stamp, values: &[f64]) -> Result<(), ProtoError> {
        self.publish_from_fn(stamp, values.len(), |i| values[i])
    }

    /// Publishes `values` behind a header the caller made, unchecked: for fault-injection
    /// tests of the readers' checks only.
    #[doc(hidden)]
    pub fn publish_with_header(
        &self,
        header: FieldHeader,
        values: &[f64],
    ) -> Result<(), ProtoError> {
        let sample = self
            .publisher
            .loan_slice_uninit(values.len())
            .map_err(|e| ipc_err("loan", &self.service, e))?;
        let mut sample = sample.write_from_slice(values);
        *sample.user_header_mut() = header;
        sample
            .send()
            .map_err(|e| ipc_err("send", &self.service, e))?;
        Ok(())
    }

    /// The header [`Self::publish`] would write for `stamp` and `len` values.
    pub fn header(&self, stamp: Stamp, len: usize) -> FieldHeader {
        FieldHeader {
            protocol_version: crate::PROTOCOL_VERSION,
            field_id: self.id as u32,
            run_id_hash: self.run_id_hash,
            window: stamp.window,
            iteration: stamp.iteration,
            components: self.components,
            tick: stamp.tick,
            time: stamp.time,
            len: len as u64,
        }
    }
}

pub struct FieldReader {
    subscriber: Subscriber<Svc, [f64], FieldHeader>,
    id: FieldId,
    run_id_hash: u64,
    service: String,
}

/// What a reader expects of the sample it reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expect {
    pub window: u64,
    pub iteration: u32,
    /// Number of f64 values (`None`: any; the consumer checks).
    pub len: Option<usize>,
}

impl FieldReader {
    pub fn id(&self) -> FieldId {
        self.id
    }

    /// The newest sample, checked against this run, this field and `expect`: a sample of
    /// another run (run id hash), another field (field id), another protocol version,
    /// another window or iteration, or another length is refused with
    /// [`ProtoError::FieldMismatch`] naming what differs; no sample is
    /// [`ProtoError::FieldMissing`].
    pub fn read(&self, expect: Expect) -> Result<FieldSample, ProtoError> {
        let sample = self.latest()?.ok_or_else(|| ProtoError::FieldMissing {
            field: self.id.key().to_string(),
            window: expect.window,
        })?;
        let h = *sample.user_header();
        let mismatch = |what: &'static str, got: String, expected: String| {
            Err(ProtoError::FieldMismatch {
                field: self.id.key().to_string(),
                what,
                got,
                expected,
            })
        };
        if h.protocol_version != crate::PROTOCOL_VERSION {
            return mismatch(
                "protocol version",
                h.protocol_version.to_string(),
                crate::PROTOCOL_VERSION.to_string(),
            );
        }
        if h.run_id_hash != self.run_id_hash {
            return mismatch(
                "run id hash",
                format!("{:#018x}", h.run_id_hash),
                format!("{:#018x}", self.run_id_hash),
            );
        }
        if h.field_id != self.id as u32 {
            let name = |v: u32| match FieldId::from_wire(v) {
                Some(f) => format!("{v} ({})", f.key()),
                None => format!("{v} (unknown)"),
            };
            return mismatch("field id", name(h.field_id), name(self.id as u32));
        }
        if (h.window, h.iteration) != (expect.window, expect.iteration) {
            return mismatch(
                "window",
                format!("{} iteration {}", h.window, h.iteration),
                format!("{} iteration {}", expect.window, expect.iteration),
            );
        }
        let len = sample.payload().len();
        if expect.len.is_some_and(|n| n != len) || h.len != len as u64 {
            return mismatch(
                "length",
                format!("{len} values (header says {})", h.len),
                expect.len.unwrap_or(h.len as usize).to_string(),
            );
        }
        Ok(sample)
    }

    /// The newest sample, dropping any older one still queued.
    pub fn latest(&self) -> Result<Option<FieldSample>, ProtoError> {
        let mut newest = None;
        while let Some(s) = self
            .subscriber
            .receive()
            .map_err(|e| ipc_err("receive", &self.service, e))?
        {
            newest = Some(s);
        }
        Ok(newest)
    }
}
