//! A hostile Zenoh session: a stranger on a served run's port without its token, for the
//! tests and `hpr soak --network-faults`. It connects as a client, subscribes to every key and
//! every liveliness token under `hpr/`, and on every frame it sees replays it, alters it and
//! forges frames of every kind on the same key (data out of sequence, goodbyes, credit,
//! heartbeats, starts, refusals, challenges, proofs); it floods HELLOs for every robot and one
//! more, and fakes each robot's liveliness token and withdraws it. It keeps what it saw, so
//! that a test can check it learnt nothing (no token, no plaintext).

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use ::zenoh::qos::CongestionControl;
use ::zenoh::{Session, Wait};

use super::{config, frame, parse, zenoh_error, BusError, ACK, BEAT, BYE, BYE_ACK, CHALLENGE, DATA, HELLO, PROOF};
use super::{seal, REFUSED, START};

/// What the hostile session does.
#[derive(Clone, Debug)]
pub struct HostileOptions {
    /// The run's robots (it also claims robot `n_robots`, which the run does not have).
    pub n_robots: usize,
    /// HELLOs with fresh nonces and session ids per robot per period.
    pub hellos_per_period: usize,
    /// How often it acts on what it saw.
    pub period: Duration,
    /// At most this many frames are kept for [`HostileReport::captured`].
    pub keep: usize,
    /// Further Zenoh sessions it opens to the world and keeps open, saying nothing (each a
    /// connection that finished Zenoh's handshake, as a real client's would).
    pub idle_sessions: usize,
}

impl Default for HostileOptions {
    fn default() -> HostileOptions {
        HostileOptions {
            n_robots: 0,
            hellos_per_period: 4,
            period: Duration::from_millis(20),
            keep: 100_000,
            idle_sessions: 0,
        }
    }
}

/// What the hostile session saw and did.
#[derive(Clone, Debug, Default)]
pub struct HostileReport {
    /// Frames received (every key under `hpr/`).
    pub frames_seen: usize,
    /// The keys they came on, and the liveliness tokens seen.
    pub keys: BTreeSet<String>,
    pub liveliness: BTreeSet<String>,
    /// The first [`HostileOptions::keep`] frames, with their keys.
    pub captured: Vec<(String, Vec<u8>)>,
    /// Frames put: replays, altered copies, forgeries, HELLOs.
    pub replayed: usize,
    pub altered: usize,
    pub forged: usize,
    pub hellos: usize,
    /// Liveliness tokens faked under a robot's key and withdrawn.
    pub tokens_faked: usize,
    /// Puts that failed (the world went away, say).
    pub failed_puts: usize,
    /// Idle sessions it managed to open.
    pub idle_sessions: usize,
}

impl HostileReport {
    /// How many of the frames kept hold `token` in any spelling: its bytes either way round,
    /// its 16 hex digits (as `hpr serve` prints it), its decimal digits.
    pub fn frames_holding(&self, token: u64) -> usize {
        let spellings = [
            token.to_le_bytes().to_vec(),
            token.to_be_bytes().to_vec(),
            format!("{token:016x}").into_bytes(),
            token.to_string().into_bytes(),
        ];
        self.captured
            .iter()
            .filter(|(_, bytes)| spellings.iter().any(|s| bytes.windows(s.len()).any(|w| w == &s[..])))
            .count()
    }
}

/// A hostile session running on its own thread until [`Hostile::finish`].
pub struct Hostile {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<HostileReport>>,
}

impl Hostile {
    /// Connects to the world at `endpoint` (retrying until `timeout`) and starts attacking.
    pub fn attach(endpoint: &str, options: HostileOptions, timeout: Duration) -> Result<Hostile, BusError> {
        let give_up = std::time::Instant::now() + timeout;
        let session = loop {
            match ::zenoh::open(config("client", &[], &[endpoint.to_string()])?).wait() {
                Ok(session) => break session,
                Err(_) if std::time::Instant::now() < give_up => std::thread::sleep(Duration::from_millis(100)),
                Err(e) => return Err(zenoh_error(format!("a hostile session connecting to {endpoint}"), e)),
            }
        };
        let (tx, frames) = mpsc::channel::<(String, Vec<u8>)>();
        let subscriber = session
            .declare_subscriber("hpr/**")
            // Not its own puts: it attacks what the others say, once each.
            .allowed_origin(::zenoh::sample::Locality::Remote)
            .callback(move |sample| {
                let _ = tx.send((sample.key_expr().as_str().to_string(), sample.payload().to_bytes().into_owned()));
            })
            .wait()
            .map_err(|e| zenoh_error("a hostile session subscribing", e))?;
        let (ltx, tokens) = mpsc::channel::<String>();
        let alive = session
            .liveliness()
            .declare_subscriber("hpr/**")
            .history(true)
            .callback(move |sample| {
                let _ = ltx.send(sample.key_expr().as_str().to_string());
            })
            .wait()
            .map_err(|e| zenoh_error("a hostile session watching liveliness", e))?;
        let mut idle = Vec::new();
        for _ in 0..options.idle_sessions {
            match ::zenoh::open(config("client", &[], &[endpoint.to_string()])?).wait() {
                Ok(session) => idle.push(session),
                Err(_) => break,
            }
        }
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = stop.clone();
        let thread = std::thread::Builder::new()
            .name("hostile".into())
            .spawn(move || {
                let mut report = attack(&session, &options, &frames, &tokens, &stopping);
                report.idle_sessions = idle.len();
                drop((subscriber, alive));
                for session in idle {
                    let _ = session.close().wait();
                }
                let _ = session.close().wait();
                report
            })
            .map_err(|e| zenoh_error("starting the hostile thread", e))?;
        Ok(Hostile { stop, thread: Some(thread) })
    }

    /// Stops attacking and says what it saw and did.
    pub fn finish(mut self) -> HostileReport {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or_default()
    }
}

impl Drop for Hostile {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A pseudo-random stream for the forgeries (seeded from the system; the attack need not be
/// reproducible, the run it attacks must be unaffected whatever it does).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

fn attack(
    session: &Session,
    options: &HostileOptions,
    frames: &mpsc::Receiver<(String, Vec<u8>)>,
    tokens: &mpsc::Receiver<String>,
    stop: &AtomicBool,
) -> HostileReport {
    let mut report = HostileReport::default();
    let seed = seal::random_nonce();
    let mut noise = Noise(u64::from_le_bytes(seed[..8].try_into().expect("8 bytes")));
    let put = |report: &mut HostileReport, key: &str, bytes: Vec<u8>| -> bool {
        let ok = session.put(key, bytes).congestion_control(CongestionControl::Drop).wait().is_ok();
        if !ok {
            report.failed_puts += 1;
        }
        ok
    };
    // Faked liveliness tokens, withdrawn a few periods later.
    let mut faked: Vec<(u32, ::zenoh::liveliness::LivelinessToken)> = Vec::new();
    while !stop.load(Ordering::SeqCst) {
        std::thread::sleep(options.period);
        let mut fresh = Vec::new();
        while let Ok((key, bytes)) = frames.try_recv() {
            fresh.push((key, bytes));
        }
        for (key, bytes) in fresh {
            report.frames_seen += 1;
            report.keys.insert(key.clone());
            if report.captured.len() < options.keep {
                report.captured.push((key.clone(), bytes.clone()));
            }
            if put(&mut report, &key, bytes.clone()) {
                report.replayed += 1;
            }
            let mut altered = bytes.clone();
            if !altered.is_empty() {
                let at = (noise.next() as usize) % altered.len();
                altered[at] ^= 1 << (noise.next() % 8);
                if put(&mut report, &key, altered) {
                    report.altered += 1;
                }
            }
            let number = parse(&bytes).map(|(_, n, _)| n).unwrap_or(0);
            let junk = noise.bytes(24);
            let mut forgeries = vec![
                frame(DATA, number + 1, &junk),
                frame(DATA, number, &junk),
                frame(DATA, u64::MAX, &[]),
                frame(ACK, u64::MAX, &[]),
                frame(BEAT, u64::MAX, &junk),
                frame(BYE, 0, &[]),
                frame(BYE_ACK, 0, &[]),
                frame(START, 0, &junk),
                frame(REFUSED, 0, &[&seed[..], &junk, b"you are refused"].concat()),
                frame(CHALLENGE, 0, &noise.bytes(48)),
                frame(PROOF, 0, &noise.bytes(48)),
            ];
            if let Some((_, _, payload)) = parse(&bytes) {
                // Answers keyed to what it saw: a refusal and a challenge on the HELLO's nonce.
                if payload.len() >= seal::NONCE {
                    let na = &payload[..seal::NONCE];
                    forgeries.push(frame(REFUSED, 0, &[na, &noise.bytes(32), b"wrong secret or token"].concat()));
                    forgeries.push(frame(CHALLENGE, 0, &[&noise.bytes(16)[..], &noise.bytes(32)].concat()));
                    forgeries.push(frame(PROOF, 0, &[na, &noise.bytes(32)].concat()));
                }
            }
            for forged in forgeries {
                if put(&mut report, &key, forged) {
                    report.forged += 1;
                }
            }
        }
        // A flood of HELLOs for every robot and one more, from session ids that do not exist.
        for robot in 0..=options.n_robots {
            for _ in 0..options.hellos_per_period {
                let zid = format!("{:x}", noise.next());
                let key = format!("hpr/run/up/{robot}/{zid}");
                if put(&mut report, &key, frame(HELLO, 0, &noise.bytes(seal::NONCE))) {
                    report.hellos += 1;
                }
            }
        }
        // Fake each robot's liveliness token under its own key, and withdraw it later.
        while let Ok(key) = tokens.try_recv() {
            if report.liveliness.insert(key.clone()) && key.contains("/alive/") {
                if let Ok(token) = session.liveliness().declare_token(key).wait() {
                    report.tokens_faked += 1;
                    faked.push((0, token));
                }
            }
        }
        for (age, _) in faked.iter_mut() {
            *age += 1;
        }
        faked.retain(|(age, _)| *age < 10);
    }
    report
}
