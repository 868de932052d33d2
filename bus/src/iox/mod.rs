//! The iceoryx2 bus: one world process and N agent processes on one host.
//!
//! Services (all under the run's prefix, `config.global.prefix`, so concurrent runs never meet):
//!
//! | service                   | pattern                  | writers     | readers    |
//! |---------------------------|--------------------------|-------------|------------|
//! | `hpr/down/<i>/<tag>`      | publish-subscribe `[u8]` | the world   | agent `i`  |
//! | `hpr/down/<i>/<tag>/wake` | event                    | the world   | agent `i`  |
//! | `hpr/up/<i>/<tag>`        | publish-subscribe `[u8]` | agent `i`   | the world  |
//! | `hpr/up/wake`             | event, event id = `i`    | every agent | the world  |
//!
//! `<tag>` is a one-way function of agent `i`'s secret (see `link_name`), so only a process
//! given the secret can name agent `i`'s link; a bus made without secrets has no `/<tag>`.
//!
//! Every sample carries a `FrameHeader`: the frame kind (data, HELLO, START, BYE), the agent it
//! concerns and a per-link sequence number that the receiver checks, so a lost or reordered
//! message is an error ([`BusError::SequenceGap`]), never silent.
//!
//! Why it is built this way: each point answers a pitfall of iceoryx2 0.10 measured on the
//! project's machines (samples dropped before a subscriber attaches, lost wake-ups under
//! concurrent notifiers, default service limits that break past about twenty processes, signal
//! handlers installed by nodes, `!Send` ports, configuration files read from the machine):
//!
//! - Lossless: safe overflow is off and each publisher has a backpressure handler that retries
//!   until [`BusOptions::send_timeout`] and then fails, so a full buffer blocks the sender
//!   instead of overwriting, and a stuck receiver costs a timeout, not a hang.
//! - Lossless only once attached: a subscriber joins a publisher's connection on its own
//!   schedule, and a sample that arrives at a full, unattached connection is dropped. Hence the
//!   HELLO/START barrier: each agent creates its receiving ports, then sends HELLO; the world
//!   receives all N (which attaches the uplinks) and answers each with START; an agent returns
//!   from [`IoxAgent::open`] only after START. The world refuses to send or receive application
//!   messages before [`IoxWorld::wait_for_agents`] succeeded.
//! - Lossless only while the sender lives: a segment is mapped by the receiver when it first
//!   reads from it, and a publisher's segment vanishes with it. A message that the receiver
//!   has not read when its sender drops is lost if it sits in a segment the receiver never
//!   mapped (iceoryx2 logs "Lost chunk"): at the first message of a link. Hence
//!   [`crate::WorldLink::shutdown`]: the world sends BYE and waits until every agent
//!   acknowledged it, i.e. read everything before it; in this project agents exit after the
//!   world's BYE. Segments are static, sized for [`BusOptions::max_message_len`], and never
//!   grow (see `create_publisher`): sparse files, of which only written pages are memory.
//! - Wake-ups: a subscriber cannot be waited on, so each data service has an event service, and
//!   a sender notifies after publishing. Receivers always drain the subscriber before waiting,
//!   and look for notifications before they block, so no wake-up is lost (see
//!   `poll_for_wake`). An agent also watches the world's pidfd: an idle agent blocks without
//!   waking until a message comes or the world dies. The world looks at every uplink about
//!   four times a second whatever the notifications say, for a frame whose notify failed.
//! - Heartbeats without the link's thread: an agent computing a long answer must tell the world
//!   it is alive, and its ports are `!Send`. Its heartbeat thread opens its own notifier on
//!   `hpr/up/wake` with event id `N + i` ([`IoxAgent`]'s `heartbeats`): a heartbeat is one
//!   notification, no frame, and the thread that answers never hands a message to another.
//! - One uplink per agent, one wake-up for all: an iceoryx2 subscriber looks at every one of its
//!   publishers' connections on each `receive`, so a single uplink with N publishers made each
//!   lockstep tick cost O(N^2). Each agent has its own uplink service instead and notifies the
//!   one `hpr/up/wake` listener with its index as the event id; the world receives only from
//!   the uplinks that were notified, as many frames as notifications, round robin, so a frame
//!   costs O(1) whatever N.
//! - Cheap waits: a listener visits every event id its service allows on each wait (iceoryx2's
//!   default is 256), so a downlink wake-up allows only id 0 and the uplink wake-up ids below
//!   2N (data, then heartbeats). Both ends block in `ppoll` on the listener's socket instead of
//!   in iceoryx2's `timed_wait`, which costs more system calls and
//!   can wait on nothing else (see `poll_for_wake`).
//! - Signals: nodes are built with [`SignalHandlingMode::Disabled`]; signals are the launcher's.
//! - Ports are `!Send`: an [`IoxWorld`] or [`IoxAgent`] lives on the thread that built it.
//! - Configuration comes from [`Config::default`] plus the prefix and [`ROOT_DIR`], never from
//!   config files found on the machine.
//! - Start-up cost: only the world scans for dead nodes; agents do not (each of N agents
//!   scanning N nodes on creation, on each service open and on exit made 64 agents take 450 ms
//!   instead of 120 ms to be ready).

mod agent;
mod hygiene;
mod world;

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, BackpressureInfo, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

pub use agent::IoxAgent;
pub use hygiene::{
    cleanup_stale, parse_prefix, random_u64, remove_abandoned_node_dirs, remove_dead_prefix, remove_prefix_leftovers,
    unique_prefix,
};
pub use world::IoxWorld;

use crate::{BusError, BusOptions};

/// Where iceoryx2 keeps its regular files (service configs, node details, port tags), instead
/// of its default `/tmp/iceoryx2/`. iceoryx2 `fsync`s each of them; on this project's machines
/// /tmp is a disk and that made creating a world of 16 agents take 400 ms instead of 11 ms. It
/// must be a tmpfs, and /dev/shm is one wherever iceoryx2 works. Its shared memory proper goes
/// to /dev/shm itself. Like the prefix, the world and its agents must agree on it.
pub const ROOT_DIR: &str = "/dev/shm/hpr_iceoryx2/";

/// The longest the world blocks on its uplink event before it looks at its subscribers again.
/// Bounds the cost of a lost wake-up (see the module docs).
pub const WAIT_SLICE: Duration = Duration::from_millis(20);

/// The longest an agent that watches no world process blocks before it looks whether the
/// world's publisher left (a bench agent, a test). An agent that watches the world's pidfd
/// blocks as long as its caller asks: wake-ups are not lost (see `poll_for_wake`).
pub const AGENT_SAFETY_SLICE: Duration = Duration::from_secs(1);

/// Filters iceoryx2's own log messages: `IOX2_LOG_LEVEL` if set, else warnings and errors. With
/// the `tracing` feature they reach the process's tracing subscriber.
pub fn init_iceoryx_logging() {
    set_log_level_from_env_or(LogLevel::Warn);
}

/// The version of the frame layout and the HELLO/START handshake.
const BUS_VERSION: u32 = 4;
/// First bytes of a HELLO payload.
const HELLO_MAGIC: [u8; 4] = *b"HPRB";

const KIND_DATA: u32 = 0;
const KIND_HELLO: u32 = 1;
const KIND_START: u32 = 2;
/// World to agent: nothing follows; acknowledge with `KIND_BYE_ACK`.
const KIND_BYE: u32 = 3;
/// Agent to world: every frame before the BYE was read.
const KIND_BYE_ACK: u32 = 4;

/// The user header of every sample. Its type name carries the layout version: a world and an
/// agent built with different layouts fail to open each other's services (`IncompatibleTypes`).
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("hpr_bus_FrameHeader_v1")]
pub(crate) struct FrameHeader {
    /// Position of this frame on its link (world to agent i, or agent i to world), from 0.
    seq: u64,
    /// On the uplink the sender, on a downlink the receiver.
    agent_idx: u32,
    /// One of the `KIND_` constants.
    kind: u32,
}

type DataPublisher = Publisher<ipc::Service, [u8], FrameHeader>;
type DataSubscriber = Subscriber<ipc::Service, [u8], FrameHeader>;
type DataService = PubSubFactory<ipc::Service, [u8], FrameHeader>;
type WakeNotifier = Notifier<ipc::Service>;
type WakeListener = Listener<ipc::Service>;

const UP_WAKE: &str = "hpr/up/wake";

/// Notifier slots of the uplink wake-up beyond two per agent (its data notifier and its
/// heartbeat notifier): a stray process that opens it cannot take the last agent's slot.
/// Agents read the number of agents as half the slots less these.
const SPARE_NOTIFIERS: usize = 2;

/// The uplink wake-up's notifier slots for `n_agents`, and back.
fn up_wake_notifiers(n_agents: usize) -> usize {
    2 * n_agents.max(1) + SPARE_NOTIFIERS
}

fn agents_of_up_wake(notifiers: usize) -> usize {
    notifiers.saturating_sub(SPARE_NOTIFIERS) / 2
}

/// The per-agent services' names. With a secret (not 0) the name holds a tag made from it, so
/// only the agent that was given the secret (and the world) can name its link: a process
/// watching /dev/shm cannot take the agent's slot by opening `hpr/down/15`. The tag is
/// SipHash-2-4 keyed with the secret: iceoryx2 writes service names into files anyone of the
/// same user can read, and the name must not give the secret away (the HELLO carries it).
fn link_name(direction: &str, agent_idx: usize, secret: u64, suffix: &str) -> String {
    if secret == 0 {
        format!("hpr/{direction}/{agent_idx}{suffix}")
    } else {
        format!("hpr/{direction}/{agent_idx}/{:016x}{suffix}", link_tag(agent_idx, secret))
    }
}

/// The one-way tag of an agent's link names (see [`link_name`]).
fn link_tag(agent_idx: usize, secret: u64) -> u64 {
    use std::hash::Hasher as _;
    let mut hasher = siphasher::sip::SipHasher24::new_with_keys(secret, !secret);
    hasher.write(b"hpr link ");
    hasher.write_u64(agent_idx as u64);
    hasher.finish()
}

fn up_data(agent_idx: usize, secret: u64) -> String {
    link_name("up", agent_idx, secret, "")
}

fn down_data(agent_idx: usize, secret: u64) -> String {
    link_name("down", agent_idx, secret, "")
}

fn down_wake(agent_idx: usize, secret: u64) -> String {
    link_name("down", agent_idx, secret, "/wake")
}

fn service_name(name: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(name).map_err(|e| BusError::iceoryx(format!("naming service {name}"), e))
}

/// Samples a subscriber may hold at once (a link service's `subscriber_max_borrowed_samples`).
const BORROWED_SAMPLES: usize = 2;

/// The iceoryx2 configuration of one run: the defaults, with the run's prefix and a small
/// expired-connection buffer.
///
/// That buffer holds the connections of publishers that left while their samples were unread
/// or borrowed, so they can still be read. Every subscriber builds it whole on creation:
/// iceoryx2's default of 128 is a slot map of 129 connections, about 470 KB of heap for each
/// subscriber, i.e. per agent in the world. A link has one publisher at a time
/// (`max_publishers(1)`), so at most a few can ever have left with samples unread; iceoryx2
/// warns below the borrowed samples, hence that many.
fn config_for(prefix: &str) -> Result<Config, BusError> {
    validate_prefix(prefix)?;
    let mut config = Config::default();
    let root_dir = Path::new(ROOT_DIR.as_bytes()).expect("ROOT_DIR is a valid iceoryx2 path");
    config.global.set_root_path(&root_dir);
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|_| BusError::InvalidPrefix {
        prefix: prefix.to_string(),
        reason: "iceoryx2 rejects it as a file name",
    })?;
    config.defaults.publish_subscribe.subscriber_expired_connection_buffer = BORROWED_SAMPLES;
    Ok(config)
}

fn validate_prefix(prefix: &str) -> Result<(), BusError> {
    let invalid = |reason| Err(BusError::InvalidPrefix { prefix: prefix.to_string(), reason });
    if prefix.is_empty() {
        return invalid("it is empty");
    }
    if prefix.len() > 64 {
        return invalid("it is longer than 64 bytes");
    }
    if !prefix.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.') {
        return invalid("only ASCII letters, digits, '_', '-' and '.' are allowed");
    }
    Ok(())
}

fn create_node(config: &Config, name: &str) -> Result<Node<ipc::Service>, BusError> {
    let node_name = NodeName::new(name).map_err(|e| BusError::iceoryx(format!("naming node {name}"), e))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| BusError::iceoryx(format!("creating node {name}"), e))
}

/// A publisher that blocks on a full receiver buffer for at most `send_timeout`, then fails the
/// send with `SendError::UnableToDeliver`; while `impatient` is set it fails at once instead.
///
/// Its data segment is static, one shared-memory object with a sample slot of
/// [`BusOptions::max_message_len`] bytes for each sample the link can hold, never resized. A
/// resizable segment costs each publisher, and each subscriber that maps it, a slot map of
/// iceoryx2's 256 possible segments, about 300 KB of heap at each end (so about 600 KB per
/// agent in the world). A static segment is a sparse file: only the pages a frame was written
/// to are memory, as with a grown segment, and the rest is address space ([`Outlet`] gives
/// back what a long frame left). Every message up to the longest `send` accepts fits, and a
/// receiver never meets a segment it has not mapped.
fn create_publisher(
    service: &DataService,
    options: &BusOptions,
    what: &str,
    impatient: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> Result<Outlet, BusError> {
    let send_timeout = options.send_timeout;
    let max_len = options.max_message_len.max(1);
    let publisher = service
        .publisher_builder()
        .initial_max_slice_len(max_len)
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(2)
        .set_backpressure_handler(move |info: &BackpressureInfo| {
            if info.elapsed_time >= send_timeout || impatient.load(std::sync::atomic::Ordering::Relaxed) {
                BackpressureAction::DiscardDataAndFail
            } else {
                BackpressureAction::Retry
            }
        })
        .create()
        .map_err(|e| BusError::iceoryx(format!("creating the publisher of {what}"), e))?;
    Ok(Outlet { publisher, max_len, written: Vec::new() })
}

/// What a long frame may leave in a sample slot before the next frame there gives it back.
const KEEP_WRITTEN: usize = 64 << 10;

/// A link's publisher, and how far frames were written into each of its sample slots.
///
/// A slot's pages stay memory once a frame was written to them (the segment is a file in
/// `/dev/shm`), for the writer and for the reader that mapped them. A link takes turns through
/// a few slots, so without this each slot would keep the longest frame it ever held: at 10,000
/// nodes about 2.5 MB a downlink and 1.3 MB an uplink, counted half to the agent and half to
/// the world. When a slot is loaned again for a frame shorter by more than [`KEEP_WRITTEN`],
/// the pages past the new frame are given back to the system (`MADV_REMOVE` punches them out
/// of the file): a loaned slot is the publisher's alone, so no reader can be looking at them.
pub(super) struct Outlet {
    publisher: DataPublisher,
    /// Bytes in each slot: at least `max_len` from the payload's start.
    max_len: usize,
    /// (payload address, bytes written there) per slot used so far; a handful.
    written: Vec<(usize, usize)>,
}

impl Outlet {
    /// Publishes the concatenation of `parts` as one frame, each part copied once, straight into
    /// the sample, and wakes the receiver.
    fn send_parts<P: AsRef<[u8]>>(
        &mut self,
        notifier: &WakeNotifier,
        header: FrameHeader,
        parts: &[P],
        what: &str,
    ) -> Result<Sent, BusError> {
        let len = parts.iter().map(|p| p.as_ref().len()).sum();
        let mut sample = self.loan(len, what)?;
        let payload = sample.payload_mut();
        let mut at = 0;
        for part in parts {
            let part = part.as_ref();
            let Some(into) = payload.get_mut(at..at + part.len()) else { break };
            // SAFETY: `into` is `part.len()` bytes of the loaned sample (checked just above),
            // which `part`, memory of this process's own, cannot overlap; `u8` has no invalid
            // values.
            unsafe { std::ptr::copy_nonoverlapping(part.as_ptr(), into.as_mut_ptr().cast::<u8>(), part.len()) };
            at += part.len();
        }
        if at != len {
            // Parts whose length changed between two looks (an odd `AsRef`): nothing is sent.
            return Err(BusError::Iceoryx {
                operation: format!("writing {len} bytes on {what}"),
                detail: format!("the frame's parts gave {at} bytes the second time they were read"),
            });
        }
        *sample.user_header_mut() = header;
        // SAFETY: every one of the `len` loaned bytes was written above (`at == len`).
        Self::publish(unsafe { sample.assume_init() }, notifier, what)
    }

    /// Publishes a frame of `len` bytes that `write` writes straight into the sample (returning
    /// how many it wrote: a frame written short or long is not sent), and wakes the receiver.
    /// The sample is zeroed first, for `write` to be handed initialised bytes.
    fn send_with(
        &mut self,
        notifier: &WakeNotifier,
        header: FrameHeader,
        len: usize,
        what: &str,
        write: impl FnOnce(&mut [u8]) -> usize,
    ) -> Result<Sent, BusError> {
        let mut sample = self.loan(len, what)?;
        let payload = sample.payload_mut();
        payload.fill(std::mem::MaybeUninit::new(0));
        // SAFETY: the `len` bytes were just initialised, and `MaybeUninit<u8>` has the layout of
        // `u8`.
        let bytes = unsafe { std::slice::from_raw_parts_mut(payload.as_mut_ptr().cast::<u8>(), len) };
        crate::check_written(len, write(bytes))?;
        *sample.user_header_mut() = header;
        // SAFETY: every byte was initialised above.
        Self::publish(unsafe { sample.assume_init() }, notifier, what)
    }

    /// A slot for a frame of `len` bytes, the pages a longer frame left past them given back.
    fn loan(
        &mut self,
        len: usize,
        what: &str,
    ) -> Result<
        iceoryx2::sample_mut_uninit::SampleMutUninit<ipc::Service, [std::mem::MaybeUninit<u8>], FrameHeader>,
        BusError,
    > {
        let mut sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| BusError::iceoryx(format!("loaning {len} bytes on {what}"), e))?;
        self.give_back_past(sample.payload_mut().as_mut_ptr() as usize, len);
        Ok(sample)
    }

    fn publish(
        sample: iceoryx2::sample_mut::SampleMut<ipc::Service, [u8], FrameHeader>,
        notifier: &WakeNotifier,
        what: &str,
    ) -> Result<Sent, BusError> {
        match sample.send() {
            Ok(0) => Ok(Sent::NoReceiver),
            Ok(_) => {
                // The data is in place before the notification, so a woken receiver finds it.
                notifier.notify().map_err(|e| BusError::iceoryx(format!("notifying on {what}"), e))?;
                Ok(Sent::Delivered)
            }
            Err(SendError::UnableToDeliver) => Ok(Sent::TimedOut),
            Err(e) => Err(BusError::iceoryx(format!("sending on {what}"), e)),
        }
    }

    /// Notes that `len` bytes are about to be written to the slot loaned at `payload`, and gives
    /// back the pages an earlier, longer frame left past them.
    fn give_back_past(&mut self, payload: usize, len: usize) {
        if len == 0 {
            // Nothing to keep track of for an empty frame (its address is still its slot's).
            return;
        }
        let slot = match self.written.iter().position(|&(at, _)| at == payload) {
            Some(slot) => slot,
            None => {
                self.written.push((payload, 0));
                self.written.len() - 1
            }
        };
        let before = self.written[slot].1;
        if before <= len + KEEP_WRITTEN {
            // Kept: the slot still holds pages up to the longer of the two.
            self.written[slot].1 = before.max(len);
            return;
        }
        self.written[slot].1 = len;
        let page = page_size();
        let start = (payload + len).next_multiple_of(page);
        let end = (payload + before).next_multiple_of(page).min((payload + self.max_len) / page * page);
        if start < end {
            // SAFETY: [start, end) lies inside this slot's payload (`max_len` bytes from
            // `payload`, page-aligned inwards past the `len` bytes about to be written), which
            // is this publisher's alone while the slot is loaned: no reference into it exists,
            // and a reader sees this slot again only once the next frame is sent.
            // `MADV_REMOVE` on a shared writable mapping of a `/dev/shm` file frees those pages
            // in the file; reading them later gives zeros. A failure only keeps the memory.
            let _ = unsafe { libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_REMOVE) };
        }
    }
}

/// The system's page size.
fn page_size() -> usize {
    static PAGE: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    // SAFETY: sysconf has no preconditions.
    *PAGE.get_or_init(|| usize::try_from(unsafe { libc::sysconf(libc::_SC_PAGESIZE) }).unwrap_or(4096).max(1))
}

/// What became of one send.
enum Sent {
    /// Delivered to the receiver's buffer.
    Delivered,
    /// No receiver is connected any more: the other end dropped its port.
    NoReceiver,
    /// The receiver's buffer stayed full for the whole send timeout.
    TimedOut,
}

/// Takes the next frame off the subscriber, copying its payload into `buf` (cleared first).
/// Returns its header and the id of the publisher that sent it.
fn receive_frame(
    subscriber: &DataSubscriber,
    buf: &mut Vec<u8>,
    what: &str,
) -> Result<Option<(FrameHeader, u128)>, BusError> {
    let sample = subscriber.receive().map_err(|e| BusError::iceoryx(format!("receiving on {what}"), e))?;
    Ok(sample.map(|sample| {
        buf.clear();
        buf.extend_from_slice(sample.payload());
        (*sample.user_header(), sample.origin().value())
    }))
}

/// What ended a wait ([`poll_for_wake`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Woke {
    /// A wake-up came, or a notification was already there: look at the subscriber.
    Maybe,
    /// Nothing came within the slice.
    TimedOut,
    /// The watched descriptor (the world's pidfd) became readable: the world exited.
    Watched,
}

/// Blocks until a notification, `watch` (the world process's pidfd, for an agent) becomes
/// readable or `slice` passed, and hands every event id that fired to `on_event` with the
/// number of notifications it got. iceoryx2's `timed_wait` costs seven system calls per
/// wake-up (four `fcntl`, a receive timeout, two receives) and can wait on nothing else; this
/// blocks in `ppoll` on the listener's socket and `watch`, and collects the event ids with the
/// non-blocking `try_wait`: an agent can block for as long as it likes, and learns of the
/// world's death at once, not by looking every few milliseconds.
///
/// Why no wake-up is lost: iceoryx2's notifier skips its datagram while the listener's
/// "already notified" flag is up, a flag `ppoll` cannot see; `try_wait` lowers it. So this
/// always calls `try_wait` before it blocks, and blocks only if that found nothing. A message
/// is published before its notification marks its event id; if the mark came before our
/// `try_wait` drained the ids, we do not block. Otherwise the notification began after our
/// `try_wait` had left the flag down. Only a notification that found the flag down sends a
/// datagram, and only a notification that sent one raises it; we are the only reader of the
/// socket, and every datagram we took came with an event id we drained after it. So when the
/// flag is up at our block, the datagram of whoever raised it is still in the socket, and
/// `ppoll` wakes. This holds for one notifier (a downlink) and for many (the uplink wake-up).
/// A spurious wake-up is possible (a datagram whose event id an earlier look took) and costs
/// one more look.
fn poll_for_wake(
    listener: &WakeListener,
    slice: Duration,
    watch: Option<std::os::fd::RawFd>,
    what: &str,
    mut on_event: impl FnMut(EventId, u64),
) -> Result<Woke, BusError> {
    if take_wakes(listener, what, &mut on_event)? > 0 {
        // Something came since the last look: let the caller look at its subscriber first.
        return Ok(Woke::Maybe);
    }
    // SAFETY: the descriptor belongs to the listener, which outlives this call; ppoll only
    // reads its readiness.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let mut pollfds = [
        libc::pollfd { fd, events: libc::POLLIN, revents: 0 },
        // A negative descriptor is ignored by ppoll.
        libc::pollfd { fd: watch.unwrap_or(-1), events: libc::POLLIN, revents: 0 },
    ];
    let timeout = libc::timespec { tv_sec: slice.as_secs() as libc::time_t, tv_nsec: slice.subsec_nanos() as _ };
    // SAFETY: two valid pollfds, a valid timespec and no signal mask.
    let ready = unsafe { libc::ppoll(pollfds.as_mut_ptr(), 2, &timeout, std::ptr::null()) };
    if ready < 0 {
        let error = std::io::Error::last_os_error();
        if error.kind() == std::io::ErrorKind::Interrupted {
            // A signal for another part of the process (the launcher's handler): look again.
            return Ok(Woke::Maybe);
        }
        return Err(BusError::iceoryx(format!("waiting on {what}"), error));
    }
    if ready == 0 {
        return Ok(Woke::TimedOut);
    }
    if pollfds[1].revents != 0 {
        return Ok(Woke::Watched);
    }
    // Take the datagram now, so the next wait's first look finds the socket empty.
    take_wakes(listener, what, on_event)?;
    Ok(Woke::Maybe)
}

/// Hands every event id that fired since the last look to `on_event`, with the number of
/// notifications it got, without blocking. Returns the number of notifications in all (an
/// interrupted look counts as many).
fn take_wakes(listener: &WakeListener, what: &str, on_event: impl FnMut(EventId, u64)) -> Result<u64, BusError> {
    use iceoryx2::port::listener::ListenerWaitError;
    let mut on_event = on_event;
    match listener.try_wait(|activation| on_event(activation.id, activation.count)) {
        Ok(notifications) => Ok(notifications),
        Err(ListenerWaitError::InterruptSignal) => Ok(u64::MAX),
        Err(e) => Err(BusError::iceoryx(format!("looking for wake-ups on {what}"), e)),
    }
}

/// The HELLO an agent sends: who it is, so the world can watch its node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Hello {
    node_id: u128,
    pid: u32,
    /// The agent's secret ([`BusOptions::secret`]): the world believes a HELLO only with the
    /// one it was given for that agent.
    secret: u64,
}

impl Hello {
    const LEN: usize = 4 + 4 + 16 + 4 + 8;

    fn encode(&self) -> [u8; Self::LEN] {
        let mut bytes = [0u8; Self::LEN];
        bytes[0..4].copy_from_slice(&HELLO_MAGIC);
        bytes[4..8].copy_from_slice(&BUS_VERSION.to_le_bytes());
        bytes[8..24].copy_from_slice(&self.node_id.to_le_bytes());
        bytes[24..28].copy_from_slice(&self.pid.to_le_bytes());
        bytes[28..36].copy_from_slice(&self.secret.to_le_bytes());
        bytes
    }

    fn decode(bytes: &[u8]) -> Result<Hello, String> {
        if bytes.len() != Self::LEN || bytes[0..4] != HELLO_MAGIC {
            return Err(format!("a HELLO of {} bytes without the bus magic", bytes.len()));
        }
        let version = u32::from_le_bytes(bytes[4..8].try_into().expect("4 bytes"));
        if version != BUS_VERSION {
            return Err(format!("bus version {version}, this world speaks {BUS_VERSION}"));
        }
        Ok(Hello {
            node_id: u128::from_le_bytes(bytes[8..24].try_into().expect("16 bytes")),
            pid: u32::from_le_bytes(bytes[24..28].try_into().expect("4 bytes")),
            secret: u64::from_le_bytes(bytes[28..36].try_into().expect("8 bytes")),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hello_round_trips_and_rejects_strangers() {
        let hello = Hello { node_id: 0x0123_4567_89ab_cdef_0011_2233_4455_6677, pid: 4242, secret: 77 };
        assert_eq!(Hello::decode(&hello.encode()), Ok(hello));
        let mut wrong_version = hello.encode();
        wrong_version[4] = 99;
        assert!(Hello::decode(&wrong_version).unwrap_err().contains("version 99"));
        assert!(Hello::decode(b"HPRB").is_err());
        assert!(Hello::decode(&[0; Hello::LEN]).is_err());
    }

    #[test]
    fn prefixes_are_checked() {
        assert!(validate_prefix("hpr_1a_0_17f_").is_ok());
        assert!(validate_prefix("a-b.c").is_ok());
        for bad in ["", "a/b", "a b", "ä", &"x".repeat(65)] {
            assert!(validate_prefix(bad).is_err(), "{bad:?} accepted");
        }
    }

    /// The static segments hold a message of `max_message_len` bytes each way, and refuse one
    /// byte more before touching iceoryx2.
    #[test]
    fn the_longest_message_crosses_both_ways() {
        use crate::{AgentLink, WorldLink};
        let prefix = unique_prefix("busu");
        let options = BusOptions { max_message_len: 3 << 20, ..BusOptions::default() };
        let longest: Vec<u8> = (0..options.max_message_len).map(|i| (i % 251) as u8).collect();
        let mut world = IoxWorld::create(&prefix, 1, options.clone()).unwrap();
        std::thread::scope(|scope| {
            let (prefix, options, expected) = (&prefix, options.clone(), &longest);
            scope.spawn(move || {
                let mut agent = IoxAgent::open(prefix, 0, options).unwrap();
                let mut buf = Vec::new();
                agent.recv_into(&mut buf, Duration::from_secs(10)).unwrap().unwrap();
                assert!(buf == *expected, "the world's message arrived changed");
                agent.send(&buf).unwrap();
                let mut longer = buf.clone();
                longer.push(0);
                assert!(matches!(agent.send(&longer), Err(BusError::MessageTooLarge { .. })));
                while !matches!(agent.recv_into(&mut buf, Duration::from_secs(10)), Err(BusError::WorldGone)) {}
            });
            world.wait_for_agents(Duration::from_secs(10)).unwrap();
            world.send(0, &longest).unwrap();
            let mut buf = Vec::new();
            world.recv_into(&mut buf, Duration::from_secs(10)).unwrap().unwrap();
            assert!(buf == longest, "the agent's message arrived changed");
            world.shutdown(Duration::from_secs(5)).unwrap();
        });
        remove_prefix_leftovers(&prefix).unwrap();
    }

    #[test]
    fn unique_prefixes_are_valid_and_distinct() {
        let first = unique_prefix("hpr");
        let second = unique_prefix("hpr");
        assert_ne!(first, second);
        assert!(first.ends_with('_'));
        assert!(validate_prefix(&first).is_ok());
    }
}
