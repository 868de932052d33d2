//! What the processes of a run need of the operating system: signals, process liveness and
//! command lines, children started cheaply in their own group, dying with the parent, and
//! watching the world through a pidfd.

use std::os::unix::process::CommandExt as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};

static SIGNALLED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    SIGNALLED.store(true, Ordering::SeqCst);
}

/// Makes SIGINT and SIGTERM set a flag instead of killing the launcher, so it can stop its
/// children and write what was computed.
pub fn install_signal_flag() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

pub fn signalled() -> bool {
    SIGNALLED.load(Ordering::SeqCst)
}

/// The flag [`install_signal_flag`]'s handler sets, for a loop that looks at it itself (a run
/// in one process: `sim::RunOptions::stop`).
pub fn signal_flag() -> &'static AtomicBool {
    &SIGNALLED
}

/// Whether a process exists and is not a zombie.
pub fn process_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            // The state follows the command name, which is in parentheses and may hold spaces.
            let state = stat.rsplit_once(')').and_then(|(_, rest)| rest.trim_start().chars().next());
            !matches!(state, Some('Z') | Some('X') | None)
        }
        Err(_) => false,
    }
}

/// Every process's pid and command line (arguments joined by spaces), from `/proc`.
pub fn command_lines() -> Vec<(u32, String)> {
    let Ok(entries) = std::fs::read_dir("/proc") else { return Vec::new() };
    let mut lines = Vec::new();
    for entry in entries.flatten() {
        let Some(pid) = entry.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        lines.push((pid, String::from_utf8_lossy(&cmdline).replace('\0', " ")));
    }
    lines
}

/// A command for a child of this launcher: no stdin or stdout, its own process group (a
/// terminal's Ctrl-C reaches only the launcher). Nothing runs between fork and exec, so the
/// standard library starts it with `posix_spawn`, which does not copy the launcher's page
/// tables: a launcher holding a big scenario starts a thousand agents in seconds, not minutes.
/// The child ties its life to the launcher itself ([`die_with_parent`]).
pub fn child_command_plain(exe: &Path) -> Command {
    let mut command = Command::new(exe);
    command.stdin(Stdio::null()).stdout(Stdio::null()).process_group(0);
    command
}

/// Called first thing by the world, agent and bench-agent processes: the kernel kills this
/// process when its parent (the launcher) dies, and if the parent died already, it exits now.
pub fn die_with_parent() {
    // SAFETY: prctl with PR_SET_PDEATHSIG only sets this process's parent-death signal.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
    }
    // Orphans are adopted by init (or a subreaper); either way the launcher is gone.
    if std::os::unix::process::parent_id() == 1 {
        std::process::exit(3);
    }
}

/// As [`child_command_plain`], with stderr appended to `log` (a panic lands in the log).
pub(crate) fn child_command(exe: &Path, log: &Path) -> Result<Command, crate::ProcsError> {
    let log_file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .map_err(|e| crate::ProcsError::failed(format!("opening {}: {e}", log.display())))?;
    let mut command = child_command_plain(exe);
    command.stderr(log_file);
    Ok(command)
}

/// When a process started, in Unix seconds, from `/proc/<pid>/stat` and the boot time.
pub fn process_start_unix_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let (_, after_name) = stat.rsplit_once(')')?;
    // Fields after the name start at the third (state); the start time is the 22nd.
    let ticks: f64 = after_name.split_whitespace().nth(19)?.parse().ok()?;
    let boot: f64 = std::fs::read_to_string("/proc/stat")
        .ok()?
        .lines()
        .find_map(|l| l.strip_prefix("btime "))?
        .trim()
        .parse()
        .ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    (hz > 0).then(|| boot + ticks / hz as f64)
}

/// A pidfd of process `pid` (readable once it has exited), or `None` where the kernel has none.
/// A pidfd is close-on-exec without asking (the only flag is PIDFD_NONBLOCK).
fn pidfd_open(pid: u32) -> Option<i32> {
    // SAFETY: pidfd_open takes a pid and flags and returns a new descriptor or -1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::pid_t, 0) };
    (fd >= 0).then_some(fd as i32)
}

/// Whether the world process still lives: a pidfd (readable once the process has exited), or,
/// where the kernel has none, its `/proc` entry.
pub struct WorldWatch {
    pid: u32,
    pidfd: Option<i32>,
}

impl WorldWatch {
    pub fn new(pid: u32) -> WorldWatch {
        WorldWatch { pid, pidfd: pidfd_open(pid) }
    }

    /// The pidfd, readable once the world has exited (none where the kernel has no pidfds).
    pub fn fd(&self) -> Option<i32> {
        self.pidfd
    }

    pub fn alive(&self) -> bool {
        match self.pidfd {
            Some(fd) => {
                let mut poll = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
                // SAFETY: one valid pollfd, no waiting.
                let ready = unsafe { libc::poll(&mut poll, 1, 0) };
                !(ready > 0 && poll.revents & libc::POLLIN != 0)
            }
            None => process_alive(self.pid),
        }
    }
}

impl Drop for WorldWatch {
    fn drop(&mut self) {
        if let Some(fd) = self.pidfd {
            // SAFETY: the descriptor is this watch's own and is not used after this.
            unsafe { libc::close(fd) };
        }
    }
}

/// Exits of child processes as events: one pidfd per child in one epoll set, so a look costs
/// one system call whatever the number of children (polling each child with `waitpid` costs
/// one per child). Each child is named by a key of the caller's; a child's exit is reported
/// once. Does not reap: the caller's `Child::try_wait` does.
pub struct ExitWatch {
    epoll: i32,
    /// Each watched child's pidfd by key.
    pidfds: std::collections::BTreeMap<u64, i32>,
    events: Vec<libc::epoll_event>,
}

impl ExitWatch {
    /// An empty watch, or `None` where the kernel has no epoll (the caller then polls each
    /// child).
    pub fn new() -> Option<ExitWatch> {
        // SAFETY: epoll_create1 takes flags and returns a new descriptor or -1.
        let epoll = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        (epoll >= 0).then(|| ExitWatch { epoll, pidfds: Default::default(), events: Vec::new() })
    }

    /// Watches child `pid` under `key` (a key not in use); false if it cannot (no pidfd).
    pub fn add(&mut self, pid: u32, key: u64) -> bool {
        let Some(fd) = pidfd_open(pid) else { return false };
        let mut event = libc::epoll_event { events: libc::EPOLLIN as u32, u64: key };
        // SAFETY: both descriptors are valid; the event is read during the call.
        if unsafe { libc::epoll_ctl(self.epoll, libc::EPOLL_CTL_ADD, fd, &mut event) } != 0 {
            // SAFETY: our own descriptor, not used after this.
            unsafe { libc::close(fd) };
            return false;
        }
        self.pidfds.insert(key, fd);
        self.events.push(libc::epoll_event { events: 0, u64: 0 });
        true
    }

    /// Waits at most `timeout` for watched children to exit and appends their keys to
    /// `exited`; each child is reported once (it leaves the watch).
    pub fn wait(&mut self, timeout: std::time::Duration, exited: &mut Vec<u64>) {
        if self.pidfds.is_empty() {
            std::thread::sleep(timeout);
            return;
        }
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: `events` has room for as many entries as the length passed (one per child
        // ever added, at least the number watched).
        let n = unsafe { libc::epoll_wait(self.epoll, self.events.as_mut_ptr(), self.events.len() as i32, ms) };
        for i in 0..n.max(0) as usize {
            let key = self.events[i].u64;
            // Level-triggered: an exited child's pidfd stays readable, so it leaves the set.
            if let Some(fd) = self.pidfds.remove(&key) {
                // SAFETY: our own descriptor; closing it also takes it out of the epoll set.
                unsafe { libc::close(fd) };
                exited.push(key);
            }
        }
    }
}

impl Drop for ExitWatch {
    fn drop(&mut self) {
        for &fd in self.pidfds.values().chain(std::iter::once(&self.epoll)) {
            // SAFETY: descriptors owned by this watch, not used after this.
            unsafe { libc::close(fd) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exits come as events, each once, under the caller's keys; a child still running is not
    /// reported.
    #[test]
    fn exit_watch_reports_each_exit_once() {
        let mut watch = ExitWatch::new().expect("epoll");
        let mut quick = Command::new("true").spawn().unwrap();
        let mut slow = Command::new("sleep").arg("30").spawn().unwrap();
        assert!(watch.add(quick.id(), 7), "no pidfd for a child");
        assert!(watch.add(slow.id(), 9));
        let mut exited = Vec::new();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        while exited.is_empty() {
            assert!(std::time::Instant::now() < deadline, "the quick child's exit never came");
            watch.wait(std::time::Duration::from_millis(50), &mut exited);
        }
        assert_eq!(exited, [7]);
        quick.wait().unwrap();
        exited.clear();
        watch.wait(std::time::Duration::from_millis(50), &mut exited);
        assert!(exited.is_empty(), "{exited:?}: reported twice, or the running child");
        slow.kill().unwrap();
        while exited.is_empty() {
            watch.wait(std::time::Duration::from_millis(50), &mut exited);
        }
        assert_eq!(exited, [9]);
        slow.wait().unwrap();
    }
}
