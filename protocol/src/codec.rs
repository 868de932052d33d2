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
use std::sync::Arc;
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

/// Encodes a message into `buf`, which must be exactly [`encoded_len`] long; returns how many
/// bytes it wrote (an encoding that does not fit is an error).
pub fn encode_into<T: Serialize>(message: &T, buf: &mut [u8]) -> Result<usize, CodecError> {
    bincode::serde::encode_into_slice(message, buf, config()).map_err(|e| CodecError::Encode(e.to_string()))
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

/// Decodes the message at the start of `bytes`, with the decode limit their length gives;
/// returns it and the bytes it took.
fn decode_prefix<T: DeserializeOwned>(bytes: &[u8]) -> Result<(T, usize), CodecError> {
    // The decode limit is a type parameter in bincode, so it comes in tiers.
    const E: usize = DECODE_EXPANSION;
    match bytes.len() {
        0..=0x1_0000 => decode_with_limit::<T, { E << 16 }>(bytes),
        0x1_0001..=0x40_0000 => decode_with_limit::<T, { E << 22 }>(bytes),
        _ => decode_with_limit::<T, { E * MAX_MESSAGE_BYTES }>(bytes),
    }
}

/// Decodes a message; the whole buffer must be one message.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let len = bytes.len();
    if len > MAX_MESSAGE_BYTES {
        return Err(CodecError::TooLong { len, max: MAX_MESSAGE_BYTES });
    }
    let (message, used) = decode_prefix::<T>(bytes)?;
    if used != len {
        return Err(CodecError::Trailing { trailing: len - used });
    }
    Ok(message)
}

/// An encoded message as a list of shared byte segments, whose concatenation is the message.
/// The world builds every robot's round from one encoding per transmission, so a message heard
/// by five hundred robots is five hundred references, not five hundred copies. The iceoryx2
/// bus copies the parts straight into the shared-memory sample (`WorldLink::send_parts`); the
/// other transports join them in one buffer first.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Frame {
    parts: Vec<Arc<[u8]>>,
}

impl Frame {
    /// A frame of one segment.
    pub fn whole(bytes: Vec<u8>) -> Frame {
        Frame { parts: vec![bytes.into()] }
    }

    /// A frame of the given segments, in order.
    pub fn from_parts(parts: Vec<Arc<[u8]>>) -> Frame {
        Frame { parts }
    }

    pub fn parts(&self) -> &[Arc<[u8]>] {
        &self.parts
    }

    /// The message's length in bytes.
    pub fn len(&self) -> usize {
        self.parts.iter().map(|p| p.len()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The message in one buffer: the segment itself when there is one, else `buffer` filled.
    pub fn contiguous<'a>(&'a self, buffer: &'a mut Vec<u8>) -> &'a [u8] {
        if let [only] = self.parts.as_slice() {
            return only;
        }
        buffer.clear();
        buffer.reserve(self.len());
        for part in &self.parts {
            buffer.extend_from_slice(part);
        }
        buffer
    }
}

/// Encodes a message as a one-segment frame.
pub fn encode_frame<T: Serialize>(message: &T) -> Result<Frame, CodecError> {
    Ok(Frame::whole(encode(message)?))
}

/// Reads across a frame's segments.
struct PartsReader<'a> {
    parts: &'a [Arc<[u8]>],
    /// Position in the current segment.
    at: usize,
    remaining: usize,
}

impl bincode::de::read::Reader for PartsReader<'_> {
    fn read(&mut self, bytes: &mut [u8]) -> Result<(), bincode::error::DecodeError> {
        if bytes.len() > self.remaining {
            return Err(bincode::error::DecodeError::UnexpectedEnd { additional: bytes.len() - self.remaining });
        }
        let mut filled = 0;
        while filled < bytes.len() {
            let part = &self.parts[0];
            let take = (part.len() - self.at).min(bytes.len() - filled);
            bytes[filled..filled + take].copy_from_slice(&part[self.at..self.at + take]);
            filled += take;
            self.at += take;
            if self.at == part.len() {
                self.parts = &self.parts[1..];
                self.at = 0;
            }
        }
        self.remaining -= bytes.len();
        Ok(())
    }

    fn peek_read(&mut self, n: usize) -> Option<&[u8]> {
        let part = self.parts.first()?;
        (part.len() - self.at >= n).then(|| &part[self.at..self.at + n])
    }

    fn consume(&mut self, n: usize) {
        self.at += n;
        self.remaining -= n;
        if let Some(part) = self.parts.first() {
            if self.at == part.len() {
                self.parts = &self.parts[1..];
                self.at = 0;
            }
        }
    }
}

fn decode_parts_with_limit<T: DeserializeOwned, const LIMIT: usize>(frame: &Frame) -> Result<T, CodecError> {
    let len = frame.len();
    let mut parts: &[Arc<[u8]>] = frame.parts();
    while parts.first().is_some_and(|p| p.is_empty()) {
        parts = &parts[1..];
    }
    let mut reader = PartsReader { parts, at: 0, remaining: len };
    let message =
        bincode::serde::decode_from_reader(&mut reader, config().with_limit::<LIMIT>()).map_err(|e| match e {
            bincode::error::DecodeError::LimitExceeded => {
                CodecError::Decode(format!("a message of {len} bytes claims more than {LIMIT} bytes when decoded"))
            }
            other => CodecError::Decode(other.to_string()),
        })?;
    if reader.remaining != 0 {
        return Err(CodecError::Trailing { trailing: reader.remaining });
    }
    Ok(message)
}

/// Decodes a frame; the whole frame must be one message (as [`decode`]).
pub fn decode_frame<T: DeserializeOwned>(frame: &Frame) -> Result<T, CodecError> {
    if let [only] = frame.parts() {
        return decode(only);
    }
    let len = frame.len();
    if len > MAX_MESSAGE_BYTES {
        return Err(CodecError::TooLong { len, max: MAX_MESSAGE_BYTES });
    }
    const E: usize = DECODE_EXPANSION;
    match len {
        0..=0x1_0000 => decode_parts_with_limit::<T, { E << 16 }>(frame),
        0x1_0001..=0x40_0000 => decode_parts_with_limit::<T, { E << 22 }>(frame),
        _ => decode_parts_with_limit::<T, { E * MAX_MESSAGE_BYTES }>(frame),
    }
}

/// A `ToAgent::Round` read a message at a time from its bytes ([`read_round`]): the header's
/// fields, then every [`crate::Heard`] of the inbox, in order, by iterating. Whoever consumes a
/// round can so merge each message before the next is decoded, instead of holding the whole
/// decoded inbox (at 10,000 nodes, megabytes of stars) at once. After the last message,
/// [`RoundReader::finish`] checks that nothing follows it.
pub struct RoundReader<'a> {
    pub step: u32,
    pub phase: crate::Phase,
    pub round: u32,
    /// Messages not read yet.
    left: u64,
    rest: &'a [u8],
    /// A message did not decode: the round ended there.
    broken: bool,
}

/// The fields of a round's header, as bincode lays them out: the variant, then the fields, then
/// the inbox's length.
#[derive(serde::Deserialize)]
struct RoundHead {
    variant: u32,
    step: u32,
    phase: crate::Phase,
    round: u32,
    len: u64,
}

/// `ToAgent::Round`'s position among `ToAgent`'s variants (bincode tags a variant by it).
const ROUND_VARIANT: u32 = 2;

/// The round in `bytes`, to be read a message at a time, or `None` when `bytes` is not a
/// `ToAgent::Round` (decode it with [`decode`]). A round whose header does not decode is an
/// error, as is one longer than [`MAX_MESSAGE_BYTES`].
pub fn read_round(bytes: &[u8]) -> Option<Result<RoundReader<'_>, CodecError>> {
    // A variant below 251 is one byte in bincode's varint.
    if bytes.first() != Some(&(ROUND_VARIANT as u8)) {
        return None;
    }
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Some(Err(CodecError::TooLong { len: bytes.len(), max: MAX_MESSAGE_BYTES }));
    }
    Some(decode_with_limit::<RoundHead, 64>(bytes).map(|(head, used)| {
        debug_assert_eq!(head.variant, ROUND_VARIANT);
        RoundReader {
            step: head.step,
            phase: head.phase,
            round: head.round,
            left: head.len,
            rest: &bytes[used..],
            broken: false,
        }
    }))
}

impl RoundReader<'_> {
    /// The messages not read yet, as the header counts them.
    pub fn left(&self) -> u64 {
        self.left
    }

    /// After the last message: an error if bytes follow it.
    pub fn finish(&self) -> Result<(), CodecError> {
        match (self.left, self.rest.len()) {
            _ if self.broken => Err(CodecError::Decode("the round broke off at a message that did not decode".into())),
            (0, 0) => Ok(()),
            (0, trailing) => Err(CodecError::Trailing { trailing }),
            (left, _) => Err(CodecError::Decode(format!("{left} messages of the round were not read"))),
        }
    }
}

impl Iterator for RoundReader<'_> {
    type Item = Result<crate::Heard, CodecError>;

    /// The next message; after an error, nothing more.
    fn next(&mut self) -> Option<Result<crate::Heard, CodecError>> {
        if self.left == 0 {
            return None;
        }
        // Each message decoded with the limit of what is left of the frame.
        match decode_prefix::<crate::Heard>(self.rest) {
            Ok((heard, used)) => {
                self.left -= 1;
                self.rest = &self.rest[used..];
                Some(Ok(heard))
            }
            Err(error) => {
                self.left = 0;
                self.rest = &[];
                self.broken = true;
                Some(Err(error))
            }
        }
    }
}

/// The frame of `ToAgent::Round { step, phase, round, inbox }` where `inbox` is given as the
/// already encoded [`crate::Heard`] messages, shared, so the world encodes each transmission
/// once whatever the number of its recipients. Its bytes equal `encode(&ToAgent::Round { .. })`
/// (tested).
pub fn round_frame(step: u32, phase: crate::Phase, round: u32, inbox: &[Arc<[u8]>]) -> Result<Frame, CodecError> {
    let mut head = encode(&crate::ToAgent::Round { step, phase, round, inbox: Vec::new() })?;
    // An empty sequence is its length, a one-byte zero, last; replace it by the real length.
    if head.pop() != Some(0) {
        return Err(CodecError::Encode("unexpected layout of an empty inbox".into()));
    }
    head.extend_from_slice(&encode(&(inbox.len() as u64))?);
    let mut parts = Vec::with_capacity(inbox.len() + 1);
    parts.push(head.into());
    parts.extend(inbox.iter().cloned());
    Ok(Frame { parts })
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
            }]
            .into(),
        }
    }

    fn heard(from: u32, body: Radio) -> Heard {
        Heard { from: RobotId(from), sent_step: 4, body }
    }

    #[test]
    fn a_message_encoded_into_a_buffer_of_its_length_is_its_encoding() {
        let message = Radio::MapDelta(delta());
        let len = encoded_len(&message).unwrap();
        let mut buf = vec![0; len];
        assert_eq!(encode_into(&message, &mut buf).unwrap(), len);
        assert_eq!(buf, encode(&message).unwrap());
        assert!(encode_into(&message, &mut buf[..len - 1]).is_err(), "one byte short");
    }

    #[test]
    fn round_trip_every_kind() {
        let messages = vec![
            ToAgent::Observe { step: 4, node: NodeId(3), view: delta() },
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
        let action = ToWorld::Action {
            step: 1,
            action: Action { move_to: Some(NodeId(2)), supports: Some(RobotId(0)) },
            tally: None,
        };
        let back: ToWorld = decode(&encode(&action).unwrap()).unwrap();
        assert_eq!(back, action);
    }

    #[test]
    fn a_round_assembled_from_encoded_messages_equals_its_encoding() {
        for n in [0usize, 1, 3, 250, 251, 300, 70_000] {
            let inbox: Vec<Heard> = (0..n).map(|i| heard(i as u32 % 7, Radio::Want(vec![NodeId(i as u32)]))).collect();
            let pieces: Vec<Arc<[u8]>> = inbox.iter().map(|m| encode(m).unwrap().into()).collect();
            let frame = round_frame(u32::MAX, Phase::Plan, 300, &pieces).unwrap();
            let message = ToAgent::Round { step: u32::MAX, phase: Phase::Plan, round: 300, inbox };
            let direct = encode(&message).unwrap();
            let mut buffer = Vec::new();
            assert_eq!(frame.contiguous(&mut buffer), direct.as_slice(), "{n} messages");
            assert_eq!(frame.len(), direct.len());
            assert_eq!(decode_frame::<ToAgent>(&frame).unwrap(), message, "decoded across segments");
        }
    }

    #[test]
    fn a_round_read_a_message_at_a_time_is_the_round_decoded_whole() {
        for n in [0usize, 1, 5] {
            let inbox: Vec<Heard> = (0..n as u32).map(|i| heard(i, Radio::MapDelta(delta()))).collect();
            let message = ToAgent::Round { step: 70_000, phase: Phase::Plan, round: 3, inbox: inbox.clone() };
            let bytes = encode(&message).unwrap();
            let mut reader = read_round(&bytes).expect("a round").unwrap();
            assert_eq!((reader.step, reader.phase, reader.round, reader.left()), (70_000, Phase::Plan, 3, n as u64));
            let read: Vec<Heard> = reader.by_ref().map(Result::unwrap).collect();
            assert_eq!(read, inbox);
            assert!(reader.finish().is_ok());
        }
        assert!(read_round(&encode(&ToAgent::Act { step: 2 }).unwrap()).is_none(), "not a round");
        // A round cut short: the messages before the cut, then an error, then nothing.
        let message = ToAgent::Round {
            step: 1,
            phase: Phase::Exchange,
            round: 0,
            inbox: vec![heard(1, Radio::Reply), heard(2, Radio::MapDelta(delta()))],
        };
        let bytes = encode(&message).unwrap();
        let mut reader = read_round(&bytes[..bytes.len() - 3]).unwrap().unwrap();
        assert_eq!(reader.next().unwrap().unwrap(), heard(1, Radio::Reply));
        assert!(reader.next().unwrap().is_err());
        assert!(reader.next().is_none());
        assert!(reader.finish().is_err());
        // Bytes after the last message; a header that does not decode.
        let mut longer = bytes.clone();
        longer.push(0);
        let mut reader = read_round(&longer).unwrap().unwrap();
        assert_eq!(reader.by_ref().count(), 2);
        assert!(matches!(reader.finish(), Err(CodecError::Trailing { trailing: 1 })));
        assert!(read_round(&[2, 0xff]).unwrap().is_err());
    }

    #[test]
    fn frames_split_anywhere_decode_and_reject_what_a_buffer_rejects() {
        let message = ToWorld::Outbox {
            step: 3,
            round: 9,
            radio: vec![RadioMessage { to: vec![RobotId(1), RobotId(400)], body: Radio::MapDelta(delta()) }],
            action: None,
            tally: None,
        };
        let bytes = encode(&message).unwrap();
        for cut in 0..=bytes.len() {
            let frame = Frame { parts: vec![bytes[..cut].into(), bytes[cut..].into()] };
            assert_eq!(decode_frame::<ToWorld>(&frame).unwrap(), message, "cut at {cut}");
            let short = Frame { parts: vec![bytes[..cut.min(bytes.len() - 1)].into(), Vec::new().into()] };
            assert!(decode_frame::<ToWorld>(&short).is_err());
            let long = Frame { parts: vec![bytes[..cut].into(), bytes[cut..].into(), vec![0u8].into()] };
            assert!(matches!(decode_frame::<ToWorld>(&long), Err(CodecError::Trailing { trailing: 1 })));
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
            edges: Vec::new().into(),
        };
        let bytes = encode(&ToAgent::Observe { step: 0, node: NodeId(0), view: big.clone() }).unwrap();
        assert!(bytes.len() > 6 << 20, "{}", bytes.len());
        let back: ToAgent = decode(&bytes).unwrap();
        assert!(matches!(back, ToAgent::Observe { view, .. } if view == big));
        let too_long = vec![0u8; MAX_MESSAGE_BYTES + 1];
        assert!(matches!(decode::<ToWorld>(&too_long), Err(CodecError::TooLong { .. })));
    }

    #[test]
    fn a_length_prefix_cannot_claim_more_than_its_share() {
        // An outbox claiming 2^40 radio messages in a handful of bytes.
        let mut bytes =
            encode(&ToWorld::Outbox { step: 1, round: 1, radio: Vec::new(), action: None, tally: None }).unwrap();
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
                action: None,
                tally: None,
            };
            let bytes = encode(&message).unwrap();
            let cut = cut.min(bytes.len() - 1);
            prop_assert!(decode::<ToWorld>(&bytes[..cut]).is_err());
        }
    }
}
