//! The keys and seals of the Zenoh bus: how a joiner proves it holds its secret without sending
//! it, and how every frame of a robot's link, both ways, is encrypted and authenticated.
//!
//! A robot's secret (the run's token for `hpr serve`, its own secret from a launcher, 0 for an
//! open world) is a MAC key here, never a payload. The handshake, with `i` the robot, `z` the
//! joiner's Zenoh session id, `na` the joiner's nonce and `nw` the world's (a MAC of `i, z, na`
//! under a key the world draws at start, so that the world keeps no state per HELLO and a
//! repeated HELLO gets the same answer):
//!
//! ```text
//! agent → world   HELLO      na
//! world → agent   CHALLENGE  nw, MAC(secret, "world" ‖ T)      T = ROOT, i, z, na, nw
//! agent → world   PROOF      na, MAC(secret, "agent" ‖ T)
//! ```
//!
//! Each side checks the other's MAC (HMAC-SHA256, compared in constant time), so neither a
//! stranger posing as the world nor one posing as the robot gets further, and a PROOF seen on
//! the network is worth nothing for another session, robot or run. Both ends then derive two
//! keys from the secret and `T`, one per direction, and every later frame (START, DATA, ACK,
//! BYE, BYE_ACK, BEAT) is sealed with ChaCha20-Poly1305 (ring): its header (kind and number) is
//! authenticated in clear, its payload encrypted. The AEAD nonce is the kind and the number,
//! which never repeat for one key: data frames count up, acknowledgements count what was read,
//! heartbeats count up, START, BYE and BYE_ACK go once.
//!
//! What a stranger on the network still sees: that a run exists, its robots' indexes and the
//! joiners' session ids (in the key names and liveliness tokens), the frames' sizes and times.
//! The secret is 64 bits: guessing it online costs a HELLO and a PROOF a try (and a logged
//! refusal); offline, from a recorded handshake, 2^63 MACs on average.

use ring::aead::{self, Aad, LessSafeKey, Nonce, UnboundKey, CHACHA20_POLY1305};
use ring::hmac;
use ring::rand::{SecureRandom, SystemRandom};

use super::{AgentIdx, HEADER, ROOT};

/// Bytes of a handshake nonce.
pub(super) const NONCE: usize = 16;
/// Bytes of a handshake MAC.
pub(super) const MAC: usize = 32;
/// Bytes a sealed frame adds to its payload (the Poly1305 tag).
pub const SEAL_OVERHEAD: usize = 16;

/// A fresh random nonce (the operating system's generator).
pub(super) fn random_nonce() -> [u8; NONCE] {
    let mut nonce = [0u8; NONCE];
    // The system generator does not fail on Linux once the kernel's pool is ready; a failure
    // would leave zeros, which only makes this handshake's nonce guessable, not its keys.
    let _ = SystemRandom::new().fill(&mut nonce);
    nonce
}

/// What both ends of one robot's handshake saw.
pub(super) struct Transcript(Vec<u8>);

impl Transcript {
    pub(super) fn new(agent_idx: AgentIdx, zid: &str, na: &[u8; NONCE], nw: &[u8; NONCE]) -> Transcript {
        let mut bytes = Vec::with_capacity(ROOT.len() + 16 + zid.len() + 2 * NONCE);
        bytes.extend_from_slice(ROOT.as_bytes());
        bytes.extend_from_slice(&(agent_idx as u64).to_le_bytes());
        bytes.extend_from_slice(&(zid.len() as u64).to_le_bytes());
        bytes.extend_from_slice(zid.as_bytes());
        bytes.extend_from_slice(na);
        bytes.extend_from_slice(nw);
        Transcript(bytes)
    }
}

/// A robot's secret as a MAC key.
pub(super) struct Secret(hmac::Key);

impl Secret {
    pub(super) fn new(secret: u64) -> Secret {
        let mut material = b"hpr zenoh secret v1 ".to_vec();
        material.extend_from_slice(&secret.to_le_bytes());
        Secret(hmac::Key::new(hmac::HMAC_SHA256, &material))
    }

    fn mac(&self, label: &[u8], parts: &[&[u8]]) -> hmac::Tag {
        let mut context = hmac::Context::with_key(&self.0);
        context.update(label);
        for part in parts {
            context.update(part);
        }
        context.sign()
    }

    fn checks(&self, label: &[u8], parts: &[&[u8]], tag: &[u8]) -> bool {
        let mut data = label.to_vec();
        for part in parts {
            data.extend_from_slice(part);
        }
        hmac::verify(&self.0, &data, tag).is_ok()
    }

    /// The world's answer to a HELLO: it knows the secret.
    pub(super) fn world_proof(&self, t: &Transcript) -> [u8; MAC] {
        to_array(self.mac(b"world", &[&t.0]))
    }

    pub(super) fn is_world_proof(&self, t: &Transcript, tag: &[u8]) -> bool {
        self.checks(b"world", &[&t.0], tag)
    }

    /// The joiner's proof: it knows the secret.
    pub(super) fn agent_proof(&self, t: &Transcript) -> [u8; MAC] {
        to_array(self.mac(b"agent", &[&t.0]))
    }

    pub(super) fn is_agent_proof(&self, t: &Transcript, tag: &[u8]) -> bool {
        self.checks(b"agent", &[&t.0], tag)
    }

    /// A refusal the joiner can believe: bound to its robot, session and nonce and the reason.
    pub(super) fn refusal(&self, agent_idx: AgentIdx, zid: &str, na: &[u8], why: &[u8]) -> [u8; MAC] {
        let idx = (agent_idx as u64).to_le_bytes();
        to_array(self.mac(b"refused", &[ROOT.as_bytes(), &idx, zid.as_bytes(), b"/", na, why]))
    }

    pub(super) fn is_refusal(&self, agent_idx: AgentIdx, zid: &str, na: &[u8], why: &[u8], tag: &[u8]) -> bool {
        let idx = (agent_idx as u64).to_le_bytes();
        self.checks(b"refused", &[ROOT.as_bytes(), &idx, zid.as_bytes(), b"/", na, why], tag)
    }

    /// The two keys of the link the handshake `t` opened.
    pub(super) fn keys(&self, t: &Transcript) -> Keys {
        let key = |label: &[u8]| {
            let tag = self.mac(label, &[&t.0]);
            // A 32-byte HMAC-SHA256 output is exactly a ChaCha20-Poly1305 key.
            let bytes = &tag.as_ref()[..CHACHA20_POLY1305.key_len()];
            LessSafeKey::new(UnboundKey::new(&CHACHA20_POLY1305, bytes).expect("a 32-byte key"))
        };
        Keys { up: Seal(key(b"key up")), down: Seal(key(b"key down")) }
    }
}

fn to_array(tag: hmac::Tag) -> [u8; MAC] {
    let mut bytes = [0u8; MAC];
    bytes.copy_from_slice(&tag.as_ref()[..MAC]);
    bytes
}

/// The world's source of challenges: `nw` is a MAC of the robot, the session and `na` under a
/// key drawn at start, so it needs no memory and cannot be predicted by a stranger.
pub(super) struct Challenger(hmac::Key);

impl Challenger {
    pub(super) fn new() -> Challenger {
        let mut key = [0u8; 32];
        let _ = SystemRandom::new().fill(&mut key);
        Challenger(hmac::Key::new(hmac::HMAC_SHA256, &key))
    }

    pub(super) fn nonce(&self, agent_idx: AgentIdx, zid: &str, na: &[u8]) -> [u8; NONCE] {
        let mut context = hmac::Context::with_key(&self.0);
        context.update(&(agent_idx as u64).to_le_bytes());
        context.update(zid.as_bytes());
        context.update(b"/");
        context.update(na);
        let mut nonce = [0u8; NONCE];
        nonce.copy_from_slice(&context.sign().as_ref()[..NONCE]);
        nonce
    }
}

/// Both directions of a robot's link.
pub(super) struct Keys {
    /// Agent to world.
    pub up: Seal,
    /// World to agent.
    pub down: Seal,
}

/// One direction's key.
pub(super) struct Seal(LessSafeKey);

fn nonce(kind: u8, number: u64) -> Nonce {
    let mut bytes = [0u8; aead::NONCE_LEN];
    bytes[0] = kind;
    bytes[4..].copy_from_slice(&number.to_le_bytes());
    Nonce::assume_unique_for_key(bytes)
}

impl Seal {
    /// The frame `[kind][number][payload sealed]`: the header authenticated, the payload
    /// encrypted. The caller never seals the same `(kind, number)` twice with one key.
    pub(super) fn seal(&self, kind: u8, number: u64, payload: &[u8]) -> Vec<u8> {
        let mut header = [0u8; HEADER];
        header[0] = kind;
        header[1..].copy_from_slice(&number.to_le_bytes());
        let mut bytes = Vec::with_capacity(HEADER + payload.len() + SEAL_OVERHEAD);
        bytes.extend_from_slice(&header);
        bytes.extend_from_slice(payload);
        let tag = self
            .0
            .seal_in_place_separate_tag(nonce(kind, number), Aad::from(header), &mut bytes[HEADER..])
            .expect("ChaCha20-Poly1305 seals any frame under 256 GiB");
        bytes.extend_from_slice(tag.as_ref());
        bytes
    }

    /// Opens a sealed frame in place: its kind, number and plaintext, or `None` when it fails
    /// authentication (forged, altered, sealed with another key, cut short).
    pub(super) fn open(&self, mut bytes: Vec<u8>) -> Option<(u8, u64, Vec<u8>)> {
        if bytes.len() < HEADER + SEAL_OVERHEAD {
            return None;
        }
        let header: [u8; HEADER] = bytes[..HEADER].try_into().ok()?;
        let kind = header[0];
        let number = u64::from_le_bytes(header[1..].try_into().ok()?);
        let plain_len = self.0.open_in_place(nonce(kind, number), Aad::from(header), &mut bytes[HEADER..]).ok()?.len();
        bytes.truncate(HEADER + plain_len);
        bytes.drain(..HEADER);
        Some((kind, number, bytes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transcript(nw: u8) -> Transcript {
        Transcript::new(3, "abc", &[1; NONCE], &[nw; NONCE])
    }

    #[test]
    fn proofs_hold_only_for_their_secret_and_transcript() {
        let secret = Secret::new(42);
        let t = transcript(2);
        assert!(secret.is_world_proof(&t, &secret.world_proof(&t)));
        assert!(secret.is_agent_proof(&t, &secret.agent_proof(&t)));
        assert!(!secret.is_agent_proof(&t, &secret.world_proof(&t)), "the two proofs differ");
        assert!(!Secret::new(43).is_agent_proof(&t, &secret.agent_proof(&t)), "another secret");
        assert!(!secret.is_agent_proof(&transcript(9), &secret.agent_proof(&t)), "another handshake");
        let refusal = secret.refusal(3, "abc", &[1; NONCE], b"taken");
        assert!(secret.is_refusal(3, "abc", &[1; NONCE], b"taken", &refusal));
        assert!(!secret.is_refusal(3, "abc", &[1; NONCE], b"too late", &refusal));
        assert!(!secret.is_refusal(4, "abc", &[1; NONCE], b"taken", &refusal));
    }

    #[test]
    fn a_sealed_frame_opens_only_unaltered_and_with_its_key() {
        let secret = Secret::new(7);
        let keys = secret.keys(&transcript(2));
        let frame = keys.down.seal(0, 5, b"observe");
        assert!(!frame.windows(7).any(|w| w == b"observe"), "the payload is encrypted");
        assert_eq!(keys.down.open(frame.clone()), Some((0, 5, b"observe".to_vec())));
        assert_eq!(keys.up.open(frame.clone()), None, "the other direction's key");
        assert_eq!(secret.keys(&transcript(3)).down.open(frame.clone()), None, "another handshake's key");
        for i in 0..frame.len() {
            let mut altered = frame.clone();
            altered[i] ^= 1;
            assert_eq!(keys.down.open(altered), None, "byte {i} altered");
        }
        assert_eq!(keys.down.open(frame[..frame.len() - 1].to_vec()), None, "cut short");
        assert_eq!(keys.down.open(keys.down.seal(1, 0, &[])), Some((1, 0, vec![])));
    }

    #[test]
    fn challenges_are_deterministic_per_hello_and_differ_between_worlds() {
        let a = Challenger::new();
        assert_eq!(a.nonce(1, "z", &[5; NONCE]), a.nonce(1, "z", &[5; NONCE]));
        assert_ne!(a.nonce(1, "z", &[5; NONCE]), a.nonce(2, "z", &[5; NONCE]));
        assert_ne!(a.nonce(1, "z", &[5; NONCE]), a.nonce(1, "y", &[5; NONCE]));
        assert_ne!(a.nonce(1, "z", &[5; NONCE]), Challenger::new().nonce(1, "z", &[5; NONCE]));
    }
}
