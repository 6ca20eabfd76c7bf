//! The geometry services: each server publishes its discretization once at setup, and
//! the service keeps it (history 1) for subscribers that open it later.

use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::{create_or_open, service_name, Svc};
use crate::names::run_id_hash;
use crate::{codec, ipc_err, Geometry, GeometryHeader, ProtoError, Role, ServiceNames};

/// Geometry subscribers per server: the orchestrator, a recorder, and two more.
const GEOMETRY_MAX_SUBSCRIBERS: usize = 4;

/// The geometry service of one server: published once at setup, kept as history (one
/// sample) so that a subscriber that opens it later still receives it.
pub struct GeometryChannel {
    factory:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], GeometryHeader>,
    role: Role,
    run_id_hash: u64,
    service: String,
}

impl GeometryChannel {
    fn build(
        node: &Node<Svc>,
        names: &ServiceNames,
        role: Role,
        create: bool,
    ) -> Result<Self, ProtoError> {
        let name = names.geometry(role);
        let builder = node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<[u8]>()
            .user_header::<GeometryHeader>()
            .max_publishers(1)
            .max_subscribers(GEOMETRY_MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .history_size(1);
        let factory = create_or_open!(builder, create, &name)?;
        Ok(Self {
            factory,
            role,
            run_id_hash: run_id_hash(names.run_id()),
            service: name,
        })
    }

    /// Creates the service (orchestrator only).
    pub fn create(node: &Node<Svc>, names: &ServiceNames, role: Role) -> Result<Self, ProtoError> {
        Self::build(node, names, role, true)
    }

    /// Opens the service (the server, a recorder, a late probe).
    pub fn open(node: &Node<Svc>, names: &ServiceNames, role: Role) -> Result<Self, ProtoError> {
        Self::build(node, names, role, false)
    }

    /// Publishes `geometry` once and returns the publisher, which must stay alive (and be
    /// [`GeometryPublisher::serve`]d) for late subscribers to receive the history.
    pub fn publish(&self, geometry: &Geometry) -> Result<GeometryPublisher, ProtoError> {
        let bytes = codec::encode(geometry)?;
        let publisher = self
            .factory
            .publisher_builder()
            .initial_max_slice_len(bytes.len().max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| ipc_err("publisher creation", &self.service, e))?;
        let sample = publisher
            .loan_slice_uninit(bytes.len())
            .map_err(|e| ipc_err("loan", &self.service, e))?;
        let mut sample = sample.write_from_slice(&bytes);
        *sample.user_header_mut() = GeometryHeader {
            protocol_version: crate::PROTOCOL_VERSION,
            role: self.role.wire(),
            run_id_hash: self.run_id_hash,
            len: bytes.len() as u64,
        };
        sample
            .send()
            .map_err(|e| ipc_err("send", &self.service, e))?;
        Ok(GeometryPublisher {
            publisher,
            service: self.service.clone(),
        })
    }

    pub fn subscriber(&self) -> Result<GeometryReader, ProtoError> {
        let subscriber = self
            .factory
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err("subscriber creation", &self.service, e))?;
        Ok(GeometryReader {
            subscriber,
            role: self.role,
            run_id_hash: self.run_id_hash,
            service: self.service.clone(),
        })
    }
}

/// Keeps a published geometry available to subscribers that connect later.
pub struct GeometryPublisher {
    publisher: Publisher<Svc, [u8], GeometryHeader>,
    service: String,
}

impl GeometryPublisher {
    /// Connects new subscribers and hands them the history (iceoryx2 delivers history
    /// from the publisher's side): call it whenever the server waits.
    pub fn serve(&self) -> Result<(), ProtoError> {
        self.publisher
            .update_connections()
            .map_err(|e| ipc_err("update connections", &self.service, e))
    }
}

pub struct GeometryReader {
    subscriber: Subscriber<Svc, [u8], GeometryHeader>,
    role: Role,
    run_id_hash: u64,
    service: String,
}

impl GeometryReader {
    /// The geometry, if it has arrived; checked against this run and server.
    pub fn try_receive(&self) -> Result<Option<Geometry>, ProtoError> {
        let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| ipc_err("receive", &self.service, e))?
        else {
            return Ok(None);
        };
        let h = *sample.user_header();
        let bad = |detail: String| {
            Err(ProtoError::Geometry {
                role: self.role.to_string(),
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
        if h.run_id_hash != self.run_id_hash || h.role != self.role.wire() {
            return bad("it belongs to another run or server".into());
        }
        if h.len != sample.payload().len() as u64 {
            return bad(format!(
                "{} bytes, the header says {}",
                sample.payload().len(),
                h.len
            ));
        }
        codec::decode(sample.payload(), h.protocol_version).map(Some)
    }

    /// Waits up to `timeout` for the geometry (polling: history arrives when the
    /// publisher next serves its connections).
    pub fn receive(&self, timeout: Duration) -> Result<Option<Geometry>, ProtoError> {
        let start = std::time::Instant::now();
        loop {
            if let Some(g) = self.try_receive()? {
                return Ok(Some(g));
            }
            if start.elapsed() >= timeout {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
