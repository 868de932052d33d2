//! The one place that knows bincode. Every message of a run, in one process or across
//! processes, is encoded here, so byte counts are real and the codec runs on every step.
//!
//! Limits are about bytes on the wire: a message longer than [`MAX_MESSAGE_BYTES`] is refused
//! before decoding, and decoding may claim at most [`DECODE_EXPANSION`] times the message's
//! length (rounded up to a power of four), so a hostile length prefix cannot make the decoder
//! allocate more than a small multiple of what it was given. Senders keep their messages far
//! below the limit: the radio moves at most [`ROUND_BUDGET`] bytes per robot and round, and
//! agents cut large radio messages into pieces of at most [`MAX_PIECE_BYTES`].

use serde::{de::DeserializeOwned, Serialize};
use thiserror::Error;

/// Largest message accepted when decoding.
pub const MAX_MESSAGE_BYTES: usize = 64 << 20;

/// How much more than its length a message may claim while it is decoded (bincode counts
/// decoded widths: a one-byte varint of a `u64` claims eight).
pub const DECODE_EXPANSION: usize = 16;

/// The most radio bytes the world delivers to one robot in one round, and the most one robot
/// sends in one round; what does not fit waits for the next round (at least one message always
/// moves). It keeps every frame of a run far below the bus's message limit.
pub const ROUND_BUDGET: usize = 2 << 20;

/// The largest radio message an agent builds: bigger map deltas, sensed lists and rosters go
/// in pieces.
pub const MAX_PIECE_BYTES: usize = 256 << 10;

#[derive(Debug, Error)]
pub enum CodecError {
    #[error("encoding failed: {0}")]
    Encode(String),
    #[error("malformed message: {0}")]
    Decode(String),
    #[error("{trailing} trailing bytes after the message")]
    Trailing { trailing: usize },
    #[error("a message of {len} bytes exceeds the limit of {max} bytes")]
    TooLong { len: usize, max: usize },
}

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// Encodes a message.
pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, CodecError> {
    bincode::serde::encode_to_vec(message, config()).map_err(|e| CodecError::Encode(e.to_string()))
}

/// The length of a message's encoding, without building it.
pub fn encoded_len<T: Serialize>(message: &T) -> Result<usize, CodecError> {
    struct Counter(usize);
    impl bincode::enc::write::Writer for Counter {
        fn write(&mut self, bytes: &[u8]) -> Result<(), bincode::error::EncodeError> {
            self.0 += bytes.len();
            Ok(())
        }
    }
    let mut counter = Counter(0);
    bincode::serde::encode_into_writer(message, &mut counter, config())
        .map_err(|e| CodecError::Encode(e.to_string()))?;
    Ok(counter.0)
}

fn decode_with_limit<T: DeserializeOwned, const LIMIT: usize>(bytes: &[u8]) -> Result<(T, usize), CodecError> {
    bincode::serde::decode_from_slice(bytes, config().with_limit::<LIMIT>()).map_err(|e| match e {
        bincode::error::DecodeError::LimitExceeded => CodecError::Decode(format!(
            "a message of {} bytes claims more than {LIMIT} bytes when decoded",
            bytes.len()
        )),
        other => CodecError::Decode(other.to_string()),
    })
}

/// Decodes a message; the whole buffer must be one message.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let len = bytes.len();
    if len > MAX_MESSAGE_BYTES {
        return Err(CodecError::TooLong { len, max: MAX_MESSAGE_BYTES });
    }
    // The decode limit is a type parameter in bincode, so it comes in tiers.
    const E: usize = DECODE_EXPANSION;
    let (message, used) = match len {
        0..=0x1_0000 => decode_with_limit::<T, { E << 16 }>(bytes)?,
        0x1_0001..=0x40_0000 => decode_with_limit::<T, { E << 22 }>(bytes)?,
        _ => decode_with_limit::<T, { E * MAX_MESSAGE_BYTES }>(bytes)?,
    };
    if used != len {
        return Err(CodecError::Trailing { trailing: len - used });
    }
    Ok(message)
}

/// The encoding of `ToAgent::Round { step, phase, round, inbox }` where `inbox` is given as the
/// already encoded [`crate::Heard`] messages, so the world encodes each transmission once
/// whatever the number of its recipients. Equal to `encode(&ToAgent::Round { .. })` (tested).
pub fn encode_round(step: u32, phase: crate::Phase, round: u32, inbox: &[&[u8]]) -> Result<Vec<u8>, CodecError> {
    let mut bytes = encode(&crate::ToAgent::Round { step, phase, round, inbox: Vec::new() })?;
    // An empty sequence is its length, a one-byte zero, last; replace it by the real length.
    if bytes.pop() != Some(0) {
        return Err(CodecError::Encode("unexpected layout of an empty inbox".into()));
    }
    bytes.extend_from_slice(&encode(&(inbox.len() as u64))?);
    bytes.reserve(inbox.iter().map(|m| m.len()).sum());
    for message in inbox {
        bytes.extend_from_slice(message);
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::*;
    use proptest::prelude::*;

    fn delta() -> MapDelta {
        MapDelta {
            nodes: vec![NodeInfo { id: NodeId(3), x: 0.25, y: 0.5 }],
            sensed: vec![NodeId(3)],
            edges: vec![EdgeInfo {
                u: NodeId(1),
                v: NodeId(3),
                cost: vec![10, 12],
                support: vec![NodeId(2)],
                c_hat: vec![1, 2, 3, 4],
            }],
        }
    }

    fn heard(from: u32, body: Radio) -> Heard {
        Heard { from: RobotId(from), body }
    }

    #[test]
    fn round_trip_every_kind() {
        let messages = vec![
            ToAgent::Observe { step: 4, node: NodeId(3), sensed: delta() },
            ToAgent::Round {
                step: 4,
                phase: Phase::Exchange,
                round: 2,
                inbox: vec![
                    heard(1, Radio::MapDelta(delta())),
                    heard(2, Radio::Hello { version: 2, robot_type: 1, base: Digest::of([NodeId(1)]) }),
                    heard(2, Radio::Reply),
                    heard(0, Radio::Confirm),
                    heard(0, Radio::Tree { root: RobotId(0), hops: 1, parent: Some(RobotId(0)) }),
                    heard(0, Radio::Sensed { relative: true, ids: vec![NodeId(4), NodeId(9)] }),
                    heard(0, Radio::Want(vec![NodeId(9)])),
                ],
            },
            ToAgent::Act { step: 4 },
            ToAgent::Finish,
        ];
        for message in messages {
            let bytes = encode(&message).unwrap();
            assert_eq!(encoded_len(&message).unwrap(), bytes.len());
            let back: ToAgent = decode(&bytes).unwrap();
            assert_eq!(back, message);
        }
        let action =
            ToWorld::Action { step: 1, action: Action { move_to: Some(NodeId(2)), supports: Some(RobotId(0)) } };
        let back: ToWorld = decode(&encode(&action).unwrap()).unwrap();
        assert_eq!(back, action);
    }

    #[test]
    fn a_round_assembled_from_encoded_messages_equals_its_encoding() {
        for n in [0usize, 1, 3, 250, 251, 300, 70_000] {
            let inbox: Vec<Heard> = (0..n).map(|i| heard(i as u32 % 7, Radio::Want(vec![NodeId(i as u32)]))).collect();
            let pieces: Vec<Vec<u8>> = inbox.iter().map(|m| encode(m).unwrap()).collect();
            let slices: Vec<&[u8]> = pieces.iter().map(Vec::as_slice).collect();
            let assembled = encode_round(u32::MAX, Phase::Plan, 300, &slices).unwrap();
            let direct = encode(&ToAgent::Round { step: u32::MAX, phase: Phase::Plan, round: 300, inbox }).unwrap();
            assert_eq!(assembled, direct, "{n} messages");
        }
    }

    #[test]
    fn trailing_bytes_are_rejected() {
        let mut bytes = encode(&ToAgent::Act { step: 1 }).unwrap();
        bytes.push(0);
        assert!(matches!(decode::<ToAgent>(&bytes), Err(CodecError::Trailing { .. })));
    }

    #[test]
    fn big_messages_within_the_limit_decode_and_longer_ones_are_refused() {
        // A delta of 12 MB on the wire: bincode's old 16 MiB limit on decoded widths refused such
        // messages; the limit is now about wire bytes.
        let n = 400_000;
        let big = MapDelta {
            nodes: (0..n).map(|i| NodeInfo { id: NodeId(i), x: 0.5, y: 0.25 }).collect(),
            sensed: Vec::new(),
            edges: Vec::new(),
        };
        let bytes = encode(&ToAgent::Observe { step: 0, node: NodeId(0), sensed: big.clone() }).unwrap();
        assert!(bytes.len() > 6 << 20, "{}", bytes.len());
        let back: ToAgent = decode(&bytes).unwrap();
        assert!(matches!(back, ToAgent::Observe { sensed, .. } if sensed == big));
        let too_long = vec![0u8; MAX_MESSAGE_BYTES + 1];
        assert!(matches!(decode::<ToWorld>(&too_long), Err(CodecError::TooLong { .. })));
    }

    #[test]
    fn a_length_prefix_cannot_claim_more_than_its_share() {
        // An outbox claiming 2^40 radio messages in a handful of bytes.
        let mut bytes = encode(&ToWorld::Outbox { step: 1, round: 1, radio: Vec::new() }).unwrap();
        bytes.pop();
        bytes.extend_from_slice(&encode(&(1u64 << 40)).unwrap());
        bytes.extend_from_slice(&[0; 16]);
        assert!(decode::<ToWorld>(&bytes).is_err());
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            let _ = decode::<ToAgent>(&bytes);
            let _ = decode::<ToWorld>(&bytes);
            let _ = decode::<RadioMessage>(&bytes);
            let _ = decode::<Heard>(&bytes);
        }

        #[test]
        fn truncated_messages_are_errors(cut in 0usize..40) {
            let message = ToWorld::Outbox {
                step: 7,
                round: 1,
                radio: vec![RadioMessage {
                    to: vec![RobotId(5)],
                    body: Radio::Sensed { relative: false, ids: vec![NodeId(1), NodeId(2), NodeId(300)] },
                }],
            };
            let bytes = encode(&message).unwrap();
            let cut = cut.min(bytes.len() - 1);
            prop_assert!(decode::<ToWorld>(&bytes[..cut]).is_err());
        }
    }
}
