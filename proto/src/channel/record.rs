//! The record services (servers and orchestrator → recorders) and the recorder status
//! service (recorders → orchestrator).
//!
//! Record services never block a publisher (safe overflow): the orchestrator keeps them
//! lossless by sending no more records than a recorder's buffer holds before the
//! recorder answers [`crate::RecorderStatus::Recorded`].

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use serde::{de::DeserializeOwned, Serialize};

use super::{create_or_open, service_name, Svc};
use crate::names::run_id_hash;
use crate::{codec, ipc_err, ProtoError, RecordHeader, RecorderStatus, Role, ServiceNames};

/// Records a recorder may hold unread on each record service. The orchestrator sends at
/// most this many records ahead of the slowest recorder's answer.
pub const RECORD_BUFFER: usize = 4;
/// Subscribers per record service: recorders and probes.
const RECORD_MAX_SUBSCRIBERS: usize = 3;
/// Recorders (status publishers) per run.
const MAX_RECORDERS: usize = 3;
/// Status messages the orchestrator may hold unread.
const STATUS_BUFFER: usize = 64;
/// First loan of a record publisher; it grows by powers of two.
const RECORD_INITIAL_BYTES: usize = 64 * 1024;
/// Wire id of the orchestrator and of a recorder in [`RecordHeader::source`].
const SOURCE_RUN: u32 = 2;
const SOURCE_RECORDER: u32 = 3;

/// Who publishes on a record service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordSource {
    /// A server's [`crate::ServerRecord`]s.
    Server(Role),
    /// The orchestrator's [`crate::RunRecord`]s.
    Run,
}

impl RecordSource {
    fn wire(self) -> u32 {
        match self {
            RecordSource::Server(role) => role.wire(),
            RecordSource::Run => SOURCE_RUN,
        }
    }
    fn service(self, names: &ServiceNames) -> String {
        match self {
            RecordSource::Server(role) => names.record(role.key()),
            RecordSource::Run => names.record("run"),
        }
    }
}

type Factory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], RecordHeader>;

/// One record service.
pub struct RecordChannel {
    factory: Factory,
    source: RecordSource,
    run_id_hash: u64,
    service: String,
}

impl RecordChannel {
    fn build(
        node: &Node<Svc>,
        names: &ServiceNames,
        source: RecordSource,
        create: bool,
    ) -> Result<Self, ProtoError> {
        let name = source.service(names);
        let builder = node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<[u8]>()
            .user_header::<RecordHeader>()
            .max_publishers(1)
            .max_subscribers(RECORD_MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(RECORD_BUFFER)
            .subscriber_max_borrowed_samples(1)
            .history_size(0)
            .enable_safe_overflow(true);
        let factory = create_or_open!(builder, create, &name)?;
        Ok(Self {
            factory,
            source,
            run_id_hash: run_id_hash(names.run_id()),
            service: name,
        })
    }

    /// Creates the service (orchestrator only).
    pub fn create(
        node: &Node<Svc>,
        names: &ServiceNames,
        source: RecordSource,
    ) -> Result<Self, ProtoError> {
        Self::build(node, names, source, true)
    }

    /// Opens the service (its publisher, a recorder).
    pub fn open(
        node: &Node<Svc>,
        names: &ServiceNames,
        source: RecordSource,
    ) -> Result<Self, ProtoError> {
        Self::build(node, names, source, false)
    }

    pub fn writer(&self) -> Result<RecordWriter, ProtoError> {
        let publisher = self
            .factory
            .publisher_builder()
            .initial_max_slice_len(RECORD_INITIAL_BYTES)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| ipc_err("publisher creation", &self.service, e))?;
        Ok(RecordWriter {
            publisher,
            source: self.source.wire(),
            run_id_hash: self.run_id_hash,
            service: self.service.clone(),
        })
    }

    pub fn reader(&self) -> Result<RecordReader, ProtoError> {
        let subscriber = self
            .factory
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err("subscriber creation", &self.service, e))?;
        Ok(RecordReader {
            subscriber,
            source: self.source.wire(),
            run_id_hash: self.run_id_hash,
            service: self.service.clone(),
        })
    }
}

/// Publishes records (bincode) on one record service.
pub struct RecordWriter {
    publisher: Publisher<Svc, [u8], RecordHeader>,
    source: u32,
    run_id_hash: u64,
    service: String,
}

impl RecordWriter {
    /// Encodes and publishes the record of `window`; returns the bytes sent.
    pub fn publish<T: Serialize>(&self, window: u64, record: &T) -> Result<usize, ProtoError> {
        let bytes = codec::encode(record)?;
        self.publisher
            .update_connections()
            .map_err(|e| ipc_err("update connections", &self.service, e))?;
        let sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(|e| ipc_err("loan", &self.service, e))?;
        let mut sample = sample.write_from_slice(&bytes);
        *sample.user_header_mut() = RecordHeader {
            protocol_version: crate::PROTOCOL_VERSION,
            source: self.source,
            run_id_hash: self.run_id_hash,
            window,
            len: bytes.len() as u64,
        };
        sample
            .send()
            .map_err(|e| ipc_err("send", &self.service, e))?;
        Ok(bytes.len())
    }
}

/// Receives records from one record service.
pub struct RecordReader {
    subscriber: Subscriber<Svc, [u8], RecordHeader>,
    source: u32,
    run_id_hash: u64,
    service: String,
}

fn check_header(
    h: &RecordHeader,
    len: usize,
    source: u32,
    run_id_hash: u64,
    service: &str,
) -> Result<(), ProtoError> {
    let bad = |detail: String| {
        Err(ProtoError::Record {
            service: service.to_string(),
            detail,
        })
    };
    if h.protocol_version != crate::PROTOCOL_VERSION {
        return bad(format!(
            "protocol version {}, expected {}",
            h.protocol_version,
            crate::PROTOCOL_VERSION
        ));
    }
    if h.run_id_hash != run_id_hash || h.source != source {
        return bad("it belongs to another run or publisher".into());
    }
    if h.len != len as u64 {
        return bad(format!("{len} bytes, the header says {}", h.len));
    }
    Ok(())
}

impl RecordReader {
    /// The next record in order, if one has arrived: its window and the decoded record.
    pub fn try_receive<T: DeserializeOwned>(&self) -> Result<Option<(u64, T)>, ProtoError> {
        let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| ipc_err("receive", &self.service, e))?
        else {
            return Ok(None);
        };
        let h = *sample.user_header();
        check_header(
            &h,
            sample.payload().len(),
            self.source,
            self.run_id_hash,
            &self.service,
        )?;
        let record = codec::decode(sample.payload(), h.protocol_version)?;
        Ok(Some((h.window, record)))
    }
}

/// The recorder status service of a run (recorders publish, the orchestrator reads), with
/// its wake-up event.
pub struct StatusChannel {
    factory: Factory,
    event: iceoryx2::service::port_factory::event::PortFactory<Svc>,
    run_id_hash: u64,
    service: String,
    event_service: String,
}

impl StatusChannel {
    fn build(node: &Node<Svc>, names: &ServiceNames, create: bool) -> Result<Self, ProtoError> {
        let name = names.recorder_status();
        let builder = node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<[u8]>()
            .user_header::<RecordHeader>()
            .max_publishers(MAX_RECORDERS)
            .max_subscribers(1)
            .subscriber_max_buffer_size(STATUS_BUFFER)
            .subscriber_max_borrowed_samples(1)
            .history_size(0)
            .enable_safe_overflow(true);
        let factory = create_or_open!(builder, create, &name)?;
        let event_name = format!("{name}/event");
        let builder = node
            .service_builder(&service_name(&event_name)?)
            .event()
            .max_notifiers(MAX_RECORDERS)
            .max_listeners(1);
        let event = create_or_open!(builder, create, &event_name)?;
        Ok(Self {
            factory,
            event,
            run_id_hash: run_id_hash(names.run_id()),
            service: name,
            event_service: event_name,
        })
    }

    /// Creates the service (orchestrator only).
    pub fn create(node: &Node<Svc>, names: &ServiceNames) -> Result<Self, ProtoError> {
        Self::build(node, names, true)
    }

    /// Opens the service (a recorder).
    pub fn open(node: &Node<Svc>, names: &ServiceNames) -> Result<Self, ProtoError> {
        Self::build(node, names, false)
    }

    pub fn sender(&self) -> Result<StatusSender, ProtoError> {
        let publisher = self
            .factory
            .publisher_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| ipc_err("publisher creation", &self.service, e))?;
        let notifier = self
            .event
            .notifier_builder()
            .create()
            .map_err(|e| ipc_err("notifier creation", &self.event_service, e))?;
        Ok(StatusSender {
            writer: RecordWriter {
                publisher,
                source: SOURCE_RECORDER,
                run_id_hash: self.run_id_hash,
                service: self.service.clone(),
            },
            notifier,
        })
    }

    pub fn receiver(&self) -> Result<StatusReceiver, ProtoError> {
        let subscriber = self
            .factory
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err("subscriber creation", &self.service, e))?;
        let listener = self
            .event
            .listener_builder()
            .create()
            .map_err(|e| ipc_err("listener creation", &self.event_service, e))?;
        Ok(StatusReceiver {
            reader: RecordReader {
                subscriber,
                source: SOURCE_RECORDER,
                run_id_hash: self.run_id_hash,
                service: self.service.clone(),
            },
            listener,
        })
    }
}

/// A recorder's end of the status service: a message writer plus the wake-up event.
pub struct StatusSender {
    writer: RecordWriter,
    notifier: Notifier<Svc>,
}

impl StatusSender {
    pub fn send(&self, status: &RecorderStatus) -> Result<(), ProtoError> {
        self.writer.publish(0, status)?;
        self.notifier
            .notify()
            .map_err(|e| ipc_err("notify", &self.writer.service, e))?;
        Ok(())
    }
}

/// The orchestrator's end of the status service.
pub struct StatusReceiver {
    reader: RecordReader,
    listener: Listener<Svc>,
}

impl StatusReceiver {
    pub fn try_recv(&self) -> Result<Option<RecorderStatus>, ProtoError> {
        Ok(self.reader.try_receive()?.map(|(_, status)| status))
    }

    /// Blocks until a status arrives or `timeout` passes (may wake early: re-check).
    pub fn wait(&self, timeout: std::time::Duration) -> Result<(), ProtoError> {
        self.listener
            .timed_wait(|_| {}, timeout)
            .map(|_| ())
            .map_err(|e| ipc_err("wait", &self.reader.service, e))
    }
}
