//! The one place that knows bincode. Every message of a run, in one process or across
//! processes, is encoded here, so byte counts are real and the codec runs on every step.

use serde::{de::DeserializeOwned, Serialize};
use thiserror::Error;

/// Largest message accepted when decoding (bigger input is rejected before allocation).
pub const MAX_MESSAGE_BYTES: usize = 16 * 1024 * 1024;

#[derive(Debug, Error)]
pub enum CodecError {
    #[error("encoding failed: {0}")]
    Encode(String),
    #[error("malformed message: {0}")]
    Decode(String),
    #[error("{trailing} trailing bytes after the message")]
    Trailing { trailing: usize },
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Encodes a message.
pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, CodecError> {
    bincode::serde::encode_to_vec(message, config()).map_err(|e| CodecError::Encode(e.to_string()))
}

/// Decodes a message; the whole buffer must be one message.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let (message, used) =
        bincode::serde::decode_from_slice(bytes, config()).map_err(|e| CodecError::Decode(e.to_string()))?;
    if used != bytes.len() {
        return Err(CodecError::Trailing { trailing: bytes.len() - used });
    }
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::*;
    use proptest::prelude::*;

    #[test]
    fn round_trip_every_kind() {
        let delta = MapDelta {
            nodes: vec![NodeInfo { id: NodeId(3), x: 0.25, y: 0.5 }],
            sensed: vec![NodeId(3)],
            edges: vec![EdgeInfo {
                u: NodeId(1),
                v: NodeId(3),
                cost: vec![10, 12],
                support: vec![NodeId(2)],
                c_hat: vec![1, 2, 3, 4],
            }],
        };
        let messages = vec![
            ToAgent::Observe { step: 4, node: NodeId(3), sensed: delta.clone() },
            ToAgent::Round {
                step: 4,
                phase: Phase::Exchange,
                round: 2,
                inbox: vec![RadioMessage { from: RobotId(1), to: None, seq: 9, body: Radio::MapDelta(delta.clone()) }],
            },
            ToAgent::Act { step: 4 },
            ToAgent::Finish,
        ];
        for message in messages {
            let bytes = encode(&message).unwrap();
            let back: ToAgent = decode(&bytes).unwrap();
            assert_eq!(back, message);
        }
        let action =
            ToWorld::Action { step: 1, action: Action { move_to: Some(NodeId(2)), supports: Some(RobotId(0)) } };
        let back: ToWorld = decode(&encode(&action).unwrap()).unwrap();
        assert_eq!(back, action);
    }

    #[test]
    fn trailing_bytes_are_rejected() {
        let mut bytes = encode(&ToAgent::Act { step: 1 }).unwrap();
        bytes.push(0);
        assert!(matches!(decode::<ToAgent>(&bytes), Err(CodecError::Trailing { .. })));
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            let _ = decode::<ToAgent>(&bytes);
            let _ = decode::<ToWorld>(&bytes);
            let _ = decode::<RadioMessage>(&bytes);
        }

        #[test]
        fn truncated_messages_are_errors(cut in 0usize..40) {
            let message = ToWorld::Outbox {
                step: 7,
                round: 1,
                radio: vec![RadioMessage {
                    from: RobotId(2),
                    to: Some(RobotId(5)),
                    seq: 1,
                    body: Radio::Reply { summary: MapSummary {
                        nodes: vec![NodeId(1), NodeId(2)], sensed: vec![NodeId(1)],
                        edges: vec![(NodeId(1), NodeId(2))] } },
                }],
            };
            let bytes = encode(&message).unwrap();
            let cut = cut.min(bytes.len() - 1);
            prop_assert!(decode::<ToWorld>(&bytes[..cut]).is_err());
        }
    }
}
