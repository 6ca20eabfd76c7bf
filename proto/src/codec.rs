//! The one place control messages are encoded: bincode 2, standard config.

use serde::{de::DeserializeOwned, Serialize};

use crate::ProtoError;

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, ProtoError> {
    bincode::serde::encode_to_vec(msg, config()).map_err(|e| ProtoError::Encode(e.to_string()))
}

/// Decodes a message of protocol `version`; trailing bytes are an error.
pub fn decode<T: DeserializeOwned>(bytes: &[u8], version: u32) -> Result<T, ProtoError> {
    let (msg, used) =
        bincode::serde::decode_from_slice(bytes, config()).map_err(|e| ProtoError::Decode {
            version,
            detail: e.to_string(),
        })?;
    if used != bytes.len() {
        return Err(ProtoError::Decode {
            version,
            detail: format!("{} trailing bytes", bytes.len() - used),
        });
    }
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::*;

    #[test]
    fn control_messages_round_trip() {
        let msgs = vec![
            ToOrchestrator::Hello(Hello {
                server: "flow-server".into(),
                build_id: build_id("flow-server", "0.1.0"),
                protocol_version: PROTOCOL_VERSION,
                pid: 42,
                dimensions: vec![2, 3],
                capabilities: vec![],
                gives: vec![FieldId::Pressure],
                takes: vec![FieldId::DamageOnCells],
            }),
            ToOrchestrator::StepDone(StepResult {
                window: 7,
                qois: vec![QoiValue {
                    name: "flux_top".into(),
                    unit: "m^2/s".into(),
                    value: -1.5e-9,
                }],
                compute_seconds: 0.25,
                counters: vec![("substeps".into(), 3)],
            }),
            ToOrchestrator::Ready(Ready {
                outputs: vec![FieldSpec {
                    id: FieldId::Pressure,
                    entities: 4,
                    components: 1,
                }],
                derived: vec![DerivedValue {
                    name: "critical_stretch".into(),
                    unit: "-".into(),
                    values: vec![2.5e-3],
                }],
            }),
            ToOrchestrator::Snapshot(Checkpoint {
                server: "solid-server".into(),
                build_id: "b".into(),
                window: 3,
                end_tick: 300,
                state: vec![1, 2, 3],
            }),
        ];
        for m in msgs {
            let bytes = encode(&m).unwrap();
            let back: ToOrchestrator = decode(&bytes, PROTOCOL_VERSION).unwrap();
            assert_eq!(back, m);
        }
        let geometry = Geometry::Mesh(MeshGeometry {
            dim: 2,
            points: vec![0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0],
            blocks: vec![CellBlock {
                kind: CellKind::Quad4,
                cells: vec![0, 1, 2, 3],
                regions: vec![0],
            }],
            region_names: vec!["rock".into()],
            boundaries: vec![BoundaryFacets {
                tag: "bottom".into(),
                facets: vec![0, 1],
            }],
        });
        let back: Geometry = decode(&encode(&geometry).unwrap(), PROTOCOL_VERSION).unwrap();
        assert_eq!(back, geometry);
        for cmd in [
            ToServer::Commit,
            ToServer::Snapshot,
            ToServer::Restore(RestoreFrom::Committed),
        ] {
            let back: ToServer = decode(&encode(&cmd).unwrap(), PROTOCOL_VERSION).unwrap();
            assert_eq!(back, cmd);
        }
    }

    #[test]
    fn garbage_is_a_decode_error() {
        let e = decode::<ToServer>(&[0xff, 0xff, 0xff], 9).unwrap_err();
        assert!(e.to_string().contains("protocol version 9"), "{e}");
        let mut ok = encode(&ToServer::Shutdown).unwrap();
        ok.push(0);
        assert!(decode::<ToServer>(&ok, PROTOCOL_VERSION).is_err());
    }
}
