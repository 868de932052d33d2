//! External agents: a robot driven by a program of the user's, in any language.
//!
//! The program (`--agent-cmd CMD`, run as `sh -c 'exec CMD'` in the directory `hpr` was started
//! in, with `HPR_ROBOT=<index>` in its environment and the running `hpr`'s folder first on its
//! PATH, so that `hpr` in CMD is this binary) reads the world's messages on its stdin and
//! answers on its stdout, one JSON line per message: each line is a `protocol::ToAgent` or
//! `protocol::ToWorld` in serde's JSON encoding (docs/agent-protocol.md, and the JSON Schema in
//! docs/agent-protocol.schema.json). Its stderr goes to the robot's log. The bus and the
//! world's rules are the same as for a built-in agent; [`ExternalAgent`] only turns messages
//! into lines and lines back into messages.
//!
//! What goes wrong is said to the world as [`ToWorld::Fault`], which fails the robot with the
//! reason in `violations`: the program exits, gives no answer within the reply timeout (the
//! step timeout; [`SETUP_TIMEOUT`] for `Setup`; a `{"Working":{"step":t}}` line restarts it), writes a line that is not a message, or answers
//! `Setup` with another protocol version (the bridge reads that `Ready` itself: the world
//! sends `Setup` in one turn with the first step's messages and wants no answer of its own to
//! it; any other answer to `Setup` is handed to the world as the turn's answer). An answer of the wrong kind (an `Action` where an
//! `Outbox` was asked for) goes to the world, which rejects it as it rejects any agent's. The
//! program is killed when its robot is done, and dies with the process that started it
//! (`PR_SET_PDEATHSIG`).

use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use protocol::{ToAgent, ToWorld, PROTOCOL_VERSION};

/// The environment variable an agent process finds its secret in (`procs`); a program started
/// for a robot never gets it.
pub const AGENT_SECRET_ENV: &str = "HPR_AGENT_SECRET";

/// The environment variable `hpr serve` and `hpr join` read the run's token from; a program
/// started for a robot never gets it either.
pub const JOIN_TOKEN_ENV: &str = "HPR_JOIN_TOKEN";

/// How long a program may take to answer `Setup` (at least; the step timeout if longer): an
/// interpreter starting beside a hundred others on a busy machine takes seconds.
pub const SETUP_TIMEOUT: Duration = Duration::from_secs(60);

/// The longest line a program may ever write (the bus's own limit on a message). A run holds
/// its programs to less: what an answer can mean in it ([`ExternalAgent::limit_lines`]), or,
/// where the bridge does not know the run, what the program could say of what it was told
/// ([`TOLD_FACTOR`]).
pub const MAX_LINE_BYTES: usize = protocol::codec::MAX_MESSAGE_BYTES;

/// Where the run's bounds are not known (an agent process knows only its robot), a program's
/// line may be this many times the bytes of every line it was sent, plus
/// [`protocol::limits::MESSAGE_FLOOR_BYTES`]: whatever an answer can mean, the program was told
/// (its map's nodes and edges, the robots it heard), in about as many bytes of JSON, and a
/// built-in agent's answer holds each of them a few times at most.
pub const TOLD_FACTOR: usize = 8;

/// The programs that drive robots: one for every robot, and some for chosen robots.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AgentCommands {
    /// Drives every robot not named in `some`.
    pub all: Option<String>,
    /// Robots and the program that drives them (a later entry wins).
    pub some: Vec<(Vec<usize>, String)>,
}

impl AgentCommands {
    /// Parses one `--agent-cmd` value: `CMD` (every robot) or `0,2=CMD` (those robots).
    pub fn add(&mut self, value: &str) -> Result<(), String> {
        let value = value.trim();
        if value.is_empty() {
            return Err("--agent-cmd: the command is empty".into());
        }
        if let Some((robots, cmd)) = value.split_once('=') {
            let robots_text = robots.trim();
            if !robots_text.is_empty() && robots_text.chars().all(|c| c.is_ascii_digit() || c == ',' || c == ' ') {
                let mut list = Vec::new();
                for part in robots_text.split(',') {
                    let part = part.trim();
                    let index = part
                        .parse::<usize>()
                        .map_err(|_| format!("--agent-cmd {value:?}: {part:?} is not a robot index (write 0,2=CMD)"))?;
                    list.push(index);
                }
                if cmd.trim().is_empty() {
                    return Err(format!("--agent-cmd {value:?}: the command after '=' is empty"));
                }
                self.some.push((list, cmd.trim().to_string()));
                return Ok(());
            }
        }
        self.all = Some(value.to_string());
        Ok(())
    }

    pub fn is_empty(&self) -> bool {
        self.all.is_none() && self.some.is_empty()
    }

    /// The program of robot `robot`, if one drives it.
    pub fn for_robot(&self, robot: usize) -> Option<&str> {
        self.some
            .iter()
            .rev()
            .find(|(robots, _)| robots.contains(&robot))
            .map(|(_, cmd)| cmd.as_str())
            .or(self.all.as_deref())
    }

    /// Checks every named robot exists.
    pub fn check(&self, n_robots: usize) -> Result<(), String> {
        for (robots, cmd) in &self.some {
            if let Some(bad) = robots.iter().find(|&&r| r >= n_robots) {
                return Err(format!(
                    "--agent-cmd {bad}=...: no robot {bad} (the scenario has robots 0 to {}) for {cmd:?}",
                    n_robots.saturating_sub(1)
                ));
            }
        }
        Ok(())
    }
}

/// Where a program's stderr goes.
#[derive(Clone, Debug)]
pub enum StderrSink {
    /// The process's log (tracing): an agent process's `agent-<i>.log`.
    Tracing,
    /// A file of JSON lines in the same form (`agent-<i>.log` of an in-process run).
    File(PathBuf),
    /// Nowhere (an in-process run that keeps no folder).
    Discard,
}

#[derive(Debug, PartialEq)]
enum Line {
    Text(String),
    /// A line longer than `most` bytes: `read` of it were read (at most a buffer more than
    /// `most`), and reading stopped there.
    TooLong {
        read: usize,
        most: usize,
    },
    End,
    Failed(String),
}

/// One robot's program, spoken to in JSON lines.
pub struct ExternalAgent {
    robot: usize,
    command: String,
    child: Child,
    stdin: Option<std::io::BufWriter<ChildStdin>>,
    lines: Receiver<Line>,
    timeout: Duration,
    /// The last step a message was about (for stderr lines and reasons).
    step: std::sync::Arc<std::sync::atomic::AtomicU32>,
    /// Lines read so far (for reasons).
    read: u64,
    /// Set once the program failed: nothing more is sent or read.
    faulted: bool,
    /// The answer due: its kind, what it answers, whether it is the last.
    pending: Option<(&'static str, String, bool)>,
    /// A failure met while sending, reported by the next `receive`.
    pending_fault: Option<String>,
    /// What the program answered `Setup` with when that was not `Ready`: the world's to reject,
    /// as the first turn's answer.
    setup_answer: Option<ToWorld>,
    /// Once set (the run was stopped), `Working` lines no longer put an answer off.
    stop: Option<&'static std::sync::atomic::AtomicBool>,
    /// The longest line the stdout reader takes, read by it at every piece of a line.
    line_limit: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    /// The run's limit was given ([`ExternalAgent::limit_lines`]); otherwise the limit follows
    /// `told`.
    limit_given: bool,
    /// Bytes of every line sent to the program.
    told: usize,
}

impl ExternalAgent {
    /// Starts `command` for robot `robot`. `timeout` bounds the wait for each answer.
    pub fn spawn(robot: usize, command: &str, timeout: Duration, stderr: StderrSink) -> Result<ExternalAgent, String> {
        let mut cmd = Command::new("/bin/sh");
        cmd.arg("-c")
            .arg(format!("exec {command}"))
            .env("HPR_ROBOT", robot.to_string())
            .env("PATH", path_with_this_hpr())
            .env_remove(AGENT_SECRET_ENV)
            .env_remove(JOIN_TOKEN_ENV)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        // SAFETY: the hook only calls prctl, which is async-signal-safe, between fork and exec.
        unsafe {
            use std::os::unix::process::CommandExt;
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL, 0, 0, 0);
                Ok(())
            });
        }
        let mut child = cmd.spawn().map_err(|e| format!("robot {robot}: cannot start {command:?}: {e}"))?;
        let stdin = child.stdin.take().map(std::io::BufWriter::new);
        let stdout = child.stdout.take().expect("piped");
        let err = child.stderr.take().expect("piped");
        // Bounded: a program that floods its stdout (a stream of `Working` lines) waits for the
        // bridge to read, instead of filling this process's memory.
        let (tx, lines) = mpsc::sync_channel(STDOUT_LINES_BUFFERED);
        let line_limit = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(told_limit(0)));
        let limit = line_limit.clone();
        std::thread::Builder::new()
            .name(format!("agent-{robot}-stdout"))
            .spawn(move || read_lines(stdout, tx, limit))
            .map_err(|e| format!("robot {robot}: {e}"))?;
        let step = std::sync::Arc::new(std::sync::atomic::AtomicU32::new(0));
        let at_step = step.clone();
        std::thread::Builder::new()
            .name(format!("agent-{robot}-stderr"))
            .spawn(move || forward_stderr(robot, err, stderr, at_step))
            .map_err(|e| format!("robot {robot}: {e}"))?;
        Ok(ExternalAgent {
            robot,
            command: command.to_string(),
            child,
            stdin,
            lines,
            timeout,
            step,
            read: 0,
            faulted: false,
            pending: None,
            pending_fault: None,
            setup_answer: None,
            stop: None,
            line_limit,
            limit_given: false,
            told: 0,
        })
    }

    /// Holds the program's lines to `bytes` (at most [`MAX_LINE_BYTES`]): what an answer can
    /// mean in the run (`world::Bounds::message_bytes`). A longer line is read no further than
    /// that and fails the robot, as a line that is not a message does.
    pub fn limit_lines(&mut self, bytes: usize) {
        self.limit_given = true;
        self.line_limit.store(bytes.min(MAX_LINE_BYTES), std::sync::atomic::Ordering::Relaxed);
    }

    /// From when `stop` is set (the run was stopped), the program's `Working` lines no longer
    /// put its answer off: a stopped run ends within the reply timeout whatever it says.
    pub fn stop_on(&mut self, stop: &'static std::sync::atomic::AtomicBool) {
        self.stop = Some(stop);
    }

    fn stopped(&self) -> bool {
        self.stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst))
    }

    /// Hands the program one message and returns its answer when the message wants one; every
    /// failure is a [`ToWorld::Fault`] naming what happened (then the program is stopped).
    pub fn handle(&mut self, message: &ToAgent) -> Option<ToWorld> {
        self.send(message);
        self.receive()
    }

    /// Writes one message to the program; its answer, if it wants one, is [`receive`]d later
    /// (so that many programs can work at once).
    ///
    /// [`receive`]: ExternalAgent::receive
    pub fn send(&mut self, message: &ToAgent) {
        if self.faulted || self.pending_fault.is_some() {
            return;
        }
        if let ToAgent::Observe { step, .. } | ToAgent::Round { step, .. } | ToAgent::Act { step } = message {
            self.step.store(*step, std::sync::atomic::Ordering::Relaxed);
        }
        if let Err(reason) = self.write(message) {
            self.pending_fault = Some(reason);
            return;
        }
        let wanted = match message {
            ToAgent::Setup(_) => {
                // `Setup` comes in one turn with the first step's messages, and the world wants
                // no answer to it: the program's `Ready` is read and checked here.
                let reason = match self.answer("Ready", what(message)) {
                    Ok(ToWorld::Ready { version, .. }) if version == PROTOCOL_VERSION => return,
                    Ok(ToWorld::Ready { version, .. }) => format!(
                        "answered Setup with protocol version {version}; this world speaks {PROTOCOL_VERSION} (the version in Setup)"
                    ),
                    Ok(ToWorld::Fault { reason }) => format!("the program said it cannot go on: {reason}"),
                    // An answer of the wrong kind goes to the world, which rejects it.
                    Ok(other) => {
                        self.setup_answer = Some(other);
                        return;
                    }
                    Err(reason) => reason,
                };
                self.pending_fault = Some(reason);
                return;
            }
            ToAgent::Observe { .. } => return,
            ToAgent::Round { .. } => "Outbox",
            ToAgent::Act { .. } => "Action",
            ToAgent::Finish => "Done",
        };
        self.pending = Some((wanted, what(message), matches!(message, ToAgent::Finish)));
    }

    /// The answer to the last message sent that wants one (`None` if none is due, or after a
    /// fault was reported).
    pub fn receive(&mut self) -> Option<ToWorld> {
        if self.faulted {
            return None;
        }
        if let Some(reason) = self.pending_fault.take() {
            return Some(self.fault(reason));
        }
        if let Some(answer) = self.setup_answer.take() {
            // The first turn's answer; what the program says to the turn's other messages is
            // read in place of later answers.
            self.pending = None;
            return Some(answer);
        }
        let (wanted, about, finish) = self.pending.take()?;
        match self.answer(wanted, about) {
            Ok(ToWorld::Fault { reason }) => Some(self.fault(format!("the program said it cannot go on: {reason}"))),
            Ok(answer) => {
                if finish {
                    self.stop();
                }
                Some(answer)
            }
            Err(reason) => Some(self.fault(reason)),
        }
    }

    fn write(&mut self, message: &ToAgent) -> Result<(), String> {
        let Some(stdin) = self.stdin.as_mut() else { return Err("its stdin is closed".into()) };
        let mut line = serde_json::to_string(message).map_err(|e| format!("encoding a message: {e}"))?;
        line.push('\n');
        if !self.limit_given {
            self.told = self.told.saturating_add(line.len());
            self.line_limit.store(told_limit(self.told), std::sync::atomic::Ordering::Relaxed);
        }
        stdin
            .write_all(line.as_bytes())
            .and_then(|()| stdin.flush())
            .map_err(|e| format!("the program stopped reading its stdin ({e}){}", self.exit_status_text()))
    }

    /// Reads lines until an answer (`Working` lines restart the wait, but for `Done`).
    fn answer(&mut self, wanted: &str, about: String) -> Result<ToWorld, String> {
        let timeout = if wanted == "Ready" { self.timeout.max(SETUP_TIMEOUT) } else { self.timeout };
        let mut deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = match self.lines.recv_timeout(left) {
                Ok(line) => line,
                Err(RecvTimeoutError::Timeout) => {
                    // A program that answered into a buffer it never flushes looks exactly like
                    // one that never answered: say which it may be while nothing ever came.
                    let silent = if self.read == 0 {
                        "; nothing has come on its stdout yet: if it wrote an answer, it may not be flushing \
                         its stdout (Python: print(..., flush=True) or python3 -u; C: fflush(stdout))"
                    } else {
                        ""
                    };
                    return Err(format!(
                        "no answer to {about} within {} ms (a {{\"Working\":{{\"step\":t}}}} line restarts the wait){silent}",
                        timeout.as_millis()
                    ));
                }
                Err(RecvTimeoutError::Disconnected) => Line::End,
            };
            match line {
                Line::Text(text) => {
                    self.read += 1;
                    if text.trim().is_empty() {
                        continue;
                    }
                    match serde_json::from_str::<ToWorld>(&text) {
                        // `Done` ends the run: a program cannot put the end off (a stopped run
                        // must end within a timeout, whatever its programs say).
                        Ok(ToWorld::Working { .. }) if wanted != "Done" && !self.stopped() => {
                            deadline = Instant::now() + timeout
                        }
                        Ok(ToWorld::Working { .. }) => {}
                        Ok(answer) => return Ok(answer),
                        Err(e) => {
                            return Err(format!(
                                "line {} of its stdout is not a message ({e}; expected {wanted}): {}",
                                self.read,
                                excerpt(&text)
                            ))
                        }
                    }
                }
                Line::TooLong { read, most } => {
                    return Err(format!(
                        "line {} of its stdout is longer than {most} bytes, the most an answer can mean in this \
                         run (reading stopped after {read} bytes of it)",
                        self.read + 1
                    ))
                }
                Line::End => {
                    return Err(format!(
                        "the program closed its stdout before answering {about}{}",
                        self.exit_status_text()
                    ))
                }
                Line::Failed(e) => return Err(format!("reading its stdout: {e}")),
            }
        }
    }

    /// ", it exited with status N" once the program is gone (waiting a moment for it).
    fn exit_status_text(&mut self) -> String {
        let until = Instant::now() + Duration::from_millis(200);
        loop {
            match self.child.try_wait() {
                // The shell's status for a command it could not find.
                Ok(Some(status)) if status.code() == Some(127) => {
                    return format!("; it exited: {status} (the shell found no such command: is it on the PATH?)")
                }
                Ok(Some(status)) => return format!("; it exited: {status}"),
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(5)),
                _ => return String::new(),
            }
        }
    }

    fn fault(&mut self, reason: String) -> ToWorld {
        self.faulted = true;
        tracing::warn!(
            robot = self.robot,
            command = self.command.as_str(),
            reason = reason.as_str(),
            "external agent failed"
        );
        self.stop();
        ToWorld::Fault { reason: format!("{:?}: {reason}", self.command) }
    }

    /// Closes its stdin, gives it a moment to exit, then kills it; always reaps it.
    fn stop(&mut self) {
        self.stdin = None;
        let until = Instant::now() + Duration::from_millis(500);
        loop {
            match self.child.try_wait() {
                Ok(Some(_)) | Err(_) => return,
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(5)),
                Ok(None) => break,
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for ExternalAgent {
    fn drop(&mut self) {
        self.stdin = None;
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// `hpr agent-json`: the built-in agent behind the JSON lines of stdin and stdout, so that the
/// bridge can be checked against the built-in run (the same results) and other languages have
/// a reference. A line that is not a message is an error naming the line. `algo` replaces the
/// algorithm `Setup` names.
pub fn serve_json_agent(algo: Option<String>) -> Result<(), JsonAgentError> {
    let mut agent = agent::Agent::new();
    let stdin = std::io::stdin().lock();
    let mut stdout = std::io::BufWriter::new(std::io::stdout().lock());
    for (index, line) in stdin.lines().enumerate() {
        let line = line.map_err(JsonAgentError::Read)?;
        if line.trim().is_empty() {
            continue;
        }
        let mut message: ToAgent = serde_json::from_str(&line)
            .map_err(|e| JsonAgentError::BadLine { line: index + 1, detail: e.to_string() })?;
        if let (ToAgent::Setup(setup), Some(algo)) = (&mut message, &algo) {
            setup.algo = algo.clone();
        }
        let finish = matches!(message, ToAgent::Finish);
        // Programs answer `Setup` with `Ready` (the bridge checks it); the built-in agent, which
        // takes it with the first step's messages, does not.
        let ready = match &message {
            ToAgent::Setup(setup) => Some(ToWorld::Ready { version: PROTOCOL_VERSION, robot: setup.robot }),
            _ => None,
        };
        if let Some(answer) = agent.handle(message).or(ready) {
            // Plain structs and enums of numbers and strings: encoding cannot fail.
            let text = serde_json::to_string(&answer).unwrap_or_default();
            writeln!(stdout, "{text}").and_then(|()| stdout.flush()).map_err(JsonAgentError::Write)?;
        }
        if finish {
            break;
        }
    }
    Ok(())
}

/// Why `hpr agent-json` stopped.
#[derive(Debug, thiserror::Error)]
pub enum JsonAgentError {
    #[error("stdin line {line}: not a message: {detail}")]
    BadLine { line: usize, detail: String },
    #[error("reading stdin: {0}")]
    Read(std::io::Error),
    #[error("writing stdout: {0}")]
    Write(std::io::Error),
}

fn what(message: &ToAgent) -> String {
    match message {
        ToAgent::Setup(_) => "Setup".into(),
        ToAgent::Observe { step, .. } => format!("Observe (step {step})"),
        ToAgent::Round { step, phase, round, .. } => format!("Round (step {step}, {phase:?} round {round})"),
        ToAgent::Act { step } => format!("Act (step {step})"),
        ToAgent::Finish => "Finish".into(),
    }
}

fn excerpt(text: &str) -> String {
    let cut: String = text.chars().take(120).collect();
    if cut.len() < text.len() {
        format!("{cut:?}...")
    } else {
        format!("{cut:?}")
    }
}

/// The line limit of a program that was sent `told` bytes, where the run's is not known.
fn told_limit(told: usize) -> usize {
    told.saturating_mul(TOLD_FACTOR).saturating_add(protocol::limits::MESSAGE_FLOOR_BYTES).min(MAX_LINE_BYTES)
}

/// Hands the bridge each line of a program's stdout, until its end, a failure, or a line longer
/// than the limit (read as each piece of a line comes, so a limit raised meanwhile counts).
fn read_lines(stdout: impl Read, tx: mpsc::SyncSender<Line>, limit: std::sync::Arc<std::sync::atomic::AtomicUsize>) {
    let mut reader = BufReader::with_capacity(1 << 16, stdout);
    loop {
        let line = read_line(&mut reader, || limit.load(std::sync::atomic::Ordering::Relaxed));
        let last = !matches!(line, Line::Text(_));
        if tx.send(line).is_err() || last {
            return;
        }
    }
}

/// One line of `reader`, without its end of line. Of a line longer than `limit()` bytes it holds
/// and consumes at most the limit and one buffer of the reader: reading stops there
/// ([`Line::TooLong`]), it never takes in the whole line.
fn read_line(reader: &mut impl BufRead, limit: impl Fn() -> usize) -> Line {
    let mut line: Vec<u8> = Vec::new();
    loop {
        let buf = match reader.fill_buf() {
            Ok(buf) => buf,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Line::Failed(e.to_string()),
        };
        if buf.is_empty() {
            // The end of its stdout; a last line without an end of line is a line still.
            return if line.is_empty() { Line::End } else { text_of(line) };
        }
        let (chunk, ends) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (&buf[..i], true),
            None => (buf, false),
        };
        let most = limit();
        if line.len() + chunk.len() > most {
            let read = line.len() + chunk.len();
            let consumed = chunk.len();
            reader.consume(consumed);
            return Line::TooLong { read, most };
        }
        line.extend_from_slice(chunk);
        let consumed = chunk.len() + usize::from(ends);
        reader.consume(consumed);
        if ends {
            return text_of(line);
        }
    }
}

/// A line's bytes as text (not UTF-8: with replacement characters), without a trailing `\r`.
fn text_of(line: Vec<u8>) -> Line {
    let mut text = String::from_utf8(line).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned());
    while text.ends_with('\r') {
        text.pop();
    }
    Line::Text(text)
}

/// Lines of a program's stdout read ahead of the bridge at most.
const STDOUT_LINES_BUFFERED: usize = 256;

/// The longest stderr line a robot's log keeps; the rest of a longer line is cut, with a note.
pub const MAX_STDERR_LINE: usize = 4096;
/// The most bytes of log a robot's stderr may fill; what comes after is read and dropped, with
/// one note, so a program that floods its stderr costs neither memory nor the disk.
pub const MAX_STDERR_LOG_BYTES: usize = 8 << 20;

/// Copies a program's stderr into the robot's log, a line at a time, each line at most
/// [`MAX_STDERR_LINE`] bytes and in all at most [`MAX_STDERR_LOG_BYTES`] of log.
fn forward_stderr(robot: usize, err: impl Read, sink: StderrSink, step: std::sync::Arc<std::sync::atomic::AtomicU32>) {
    use std::io::BufRead as _;
    let mut reader = BufReader::with_capacity(64 << 10, err);
    let mut file = match &sink {
        StderrSink::File(path) => {
            std::fs::OpenOptions::new().create(true).append(true).open(path).ok().map(std::io::BufWriter::new)
        }
        _ => None,
    };
    let mut logged = 0usize;
    let full = std::cell::Cell::new(false);
    let mut emit = |line: &[u8], cut: usize| {
        if full.get() {
            return;
        }
        let at = step.load(std::sync::atomic::Ordering::Relaxed);
        let mut text = String::from_utf8_lossy(line).trim_end_matches('\r').to_string();
        if cut > 0 {
            text += &format!(" [{cut} more bytes of this line cut]");
        }
        if logged + text.len() > MAX_STDERR_LOG_BYTES {
            full.set(true);
            text = format!("[stderr beyond {} MiB of log dropped from here on]", MAX_STDERR_LOG_BYTES >> 20);
        }
        match &sink {
            StderrSink::Tracing => tracing::info!(step = at, robot, line = text.as_str(), "stderr"),
            StderrSink::File(_) => {
                if let Some(file) = file.as_mut() {
                    let json = serde_json::json!({"level": "INFO", "message": "stderr", "step": at, "robot": robot, "line": text});
                    let _ = writeln!(file, "{json}");
                    let _ = file.flush();
                }
            }
            StderrSink::Discard => {}
        }
        // The JSON around a line: at most about two hundred bytes (tracing's, with its
        // timestamp and target, is the longer).
        logged += text.len() + 200;
    };
    let mut line = Vec::new();
    let mut cut = 0usize;
    loop {
        let buf = match reader.fill_buf() {
            Ok([]) | Err(_) => break,
            Ok(buf) => buf,
        };
        let (chunk, ends) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (&buf[..i], true),
            None => (buf, false),
        };
        if !full.get() {
            let take = chunk.len().min(MAX_STDERR_LINE.saturating_sub(line.len()));
            line.extend_from_slice(&chunk[..take]);
            cut += chunk.len() - take;
        }
        let consumed = chunk.len() + usize::from(ends);
        reader.consume(consumed);
        if ends {
            emit(&line, cut);
            line.clear();
            cut = 0;
        }
    }
    if !line.is_empty() || cut > 0 {
        emit(&line, cut);
    }
}

/// The PATH a program is started with: the folder of the running `hpr` first, so that `hpr`
/// in a command (`--agent-cmd "hpr agent-json"`) is this very binary, also under `cargo run`
/// where no `hpr` is on the PATH; then the PATH `hpr` was started with.
fn path_with_this_hpr() -> std::ffi::OsString {
    let inherited = std::env::var_os("PATH").unwrap_or_default();
    let Some(folder) = std::env::current_exe().ok().and_then(|exe| exe.parent().map(PathBuf::from)) else {
        return inherited;
    };
    let mut folders = vec![folder];
    folders.extend(std::env::split_paths(&inherited));
    std::env::join_paths(folders).unwrap_or(inherited)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agent_cmd_values_parse() {
        let mut cmds = AgentCommands::default();
        cmds.add("python3 a.py").unwrap();
        cmds.add("0,2=python3 b.py --x=1").unwrap();
        cmds.add("2 = ./c").unwrap();
        assert_eq!(cmds.for_robot(0), Some("python3 b.py --x=1"));
        assert_eq!(cmds.for_robot(1), Some("python3 a.py"));
        assert_eq!(cmds.for_robot(2), Some("./c"));
        // An '=' that does not follow robot indices is part of the command.
        let mut other = AgentCommands::default();
        other.add("env X=1 ./agent").unwrap();
        assert_eq!(other.all.as_deref(), Some("env X=1 ./agent"));
        assert!(other.add("1,x=./a").is_ok(), "not indices: the whole value is the command");
        assert!(AgentCommands::default().add("  ").is_err());
        assert!(AgentCommands::default().add("1=").is_err());
        assert!(cmds.check(3).is_ok());
        let err = cmds.check(2).unwrap_err();
        assert!(err.contains("no robot 2"), "{err}");
    }

    /// A reader that counts the bytes taken from it.
    struct Counted<R> {
        inner: R,
        taken: std::rc::Rc<std::cell::Cell<usize>>,
    }

    impl<R: Read> Read for Counted<R> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.inner.read(buf)?;
            self.taken.set(self.taken.get() + n);
            Ok(n)
        }
    }

    /// A line longer than the limit is cut off where the limit is passed: the reader holds and
    /// takes in at most the limit and one buffer of it, not the whole line; the lines before it
    /// come whole.
    #[test]
    fn a_line_over_the_limit_is_cut_off_without_being_read_whole() {
        let limit = 100_000;
        let long = 20 << 20;
        let mut input = b"{\"Working\":{\"step\":0}}\r\n".to_vec();
        input.extend(std::iter::repeat_n(b'7', long));
        input.extend(b"\nafter\n");
        let taken = std::rc::Rc::new(std::cell::Cell::new(0));
        let counted = Counted { inner: std::io::Cursor::new(input), taken: taken.clone() };
        let mut reader = BufReader::with_capacity(1 << 16, counted);
        assert_eq!(read_line(&mut reader, || limit), Line::Text("{\"Working\":{\"step\":0}}".into()));
        let Line::TooLong { read, most } = read_line(&mut reader, || limit) else { panic!("the line is too long") };
        assert_eq!(most, limit);
        assert!(read > limit && read <= limit + (1 << 16), "{read} bytes held");
        assert!(taken.get() <= limit + 2 * (1 << 16), "{} bytes taken in of a line of {long}", taken.get());
        // At the limit exactly a line is whole; a limit raised meanwhile counts for the rest.
        let mut exact = BufReader::new(std::io::Cursor::new(b"12345\n123456".to_vec()));
        assert_eq!(read_line(&mut exact, || 5), Line::Text("12345".into()));
        assert_eq!(read_line(&mut exact, || 5), Line::TooLong { read: 6, most: 5 });
        let mut end = BufReader::new(std::io::Cursor::new(b"last".to_vec()));
        assert_eq!(read_line(&mut end, || 5), Line::Text("last".into()));
        assert_eq!(read_line(&mut end, || 5), Line::End);
    }

    /// Where the run is not known, a program's lines may be as long as a few times what it was
    /// told; once the run's limit is given, that is the limit.
    #[test]
    fn the_line_limit_follows_what_the_program_was_told_until_the_run_gives_its_own() {
        let mut program =
            ExternalAgent::spawn(0, "cat > /dev/null", Duration::from_secs(5), StderrSink::Discard).unwrap();
        let limit = |p: &ExternalAgent| p.line_limit.load(std::sync::atomic::Ordering::Relaxed);
        assert_eq!(limit(&program), protocol::limits::MESSAGE_FLOOR_BYTES);
        let round = ToAgent::Round { step: 0, phase: protocol::Phase::Exchange, round: 0, inbox: Vec::new() };
        program.send(&round);
        let told = serde_json::to_string(&round).unwrap().len() + 1;
        assert_eq!(limit(&program), protocol::limits::MESSAGE_FLOOR_BYTES + TOLD_FACTOR * told);
        program.limit_lines(12_345);
        program.send(&round);
        assert_eq!(limit(&program), 12_345);
    }

    /// A program that reads but never writes a line (as one that does not flush its stdout
    /// looks) is told it may not be flushing; one that answered earlier lines is not.
    #[test]
    fn a_silent_program_is_told_it_may_not_be_flushing() {
        let round = ToAgent::Round { step: 0, phase: protocol::Phase::Exchange, round: 0, inbox: Vec::new() };
        let timeout = Duration::from_millis(300);
        let mut silent = ExternalAgent::spawn(0, "sleep 30", timeout, StderrSink::Discard).unwrap();
        let Some(ToWorld::Fault { reason }) = silent.handle(&round) else { panic!("a fault was expected") };
        assert!(reason.contains("no answer to") && reason.contains("may not be flushing its stdout"), "{reason}");
        let script = std::env::temp_dir().join(format!("hpr-answer-once-{}.sh", std::process::id()));
        std::fs::write(&script, "read l\necho '{\"Outbox\":{\"step\":0,\"round\":0,\"radio\":[]}}'\ncat > /dev/null\n")
            .unwrap();
        let command = format!("sh {}", script.display());
        let mut late = ExternalAgent::spawn(0, &command, timeout, StderrSink::Discard).unwrap();
        assert!(matches!(late.handle(&round), Some(ToWorld::Outbox { .. })));
        let Some(ToWorld::Fault { reason }) = late.handle(&round) else { panic!("a fault was expected") };
        assert!(reason.contains("no answer to") && !reason.contains("flushing"), "{reason}");
        std::fs::remove_file(&script).unwrap();
    }
}
