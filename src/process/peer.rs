//! A peer process whose output lines arrive on channels, read on threads of their own:
//! waiting for its readiness line (`ready NAME`, `telerun: loop running`) is bounded, and a
//! child that prints a lot never blocks on a full pipe. The bench's processes and the tests'
//! are started this way.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use super::child::{ChildGroup, SpawnError};

/// One of a peer's output streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Its standard output.
    Stdout,
    /// Its standard error.
    Stderr,
}

impl std::fmt::Display for Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Stdout => "stdout",
            Self::Stderr => "stderr",
        })
    }
}

/// Why a line or an exit did not come.
#[derive(Debug, thiserror::Error)]
pub enum WaitError {
    /// No line starting with the prefix came in time: the lines that came instead.
    #[error("no line starting with `{prefix}` on {stream} within {timeout:?} (got {seen:?})")]
    Timeout {
        stream: Stream,
        prefix: String,
        timeout: Duration,
        seen: Vec<String>,
    },
    /// The stream ended (the peer exited) before such a line: the lines it had printed.
    #[error("{stream} ended before a line starting with `{prefix}` (got {seen:?})")]
    Closed {
        stream: Stream,
        prefix: String,
        seen: Vec<String>,
    },
    /// The peer did not exit in time (it is stopped when the [`Peer`] is dropped).
    #[error("the process did not exit within {0:?}")]
    NoExit(Duration),
    /// Waiting for the peer failed.
    #[error("waiting for the process: {0}")]
    Wait(#[source] std::io::Error),
}

/// How a peer ended: its exit status and the lines it printed that had not been read.
#[derive(Debug)]
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: Vec<String>,
    pub stderr: Vec<String>,
}

/// A child process ([`ChildGroup`]: stopped with everything it started when dropped) with its
/// stdin closed and its stdout and stderr lines on channels.
#[derive(Debug)]
pub struct Peer {
    child: ChildGroup,
    stdout: Receiver<String>,
    stderr: Receiver<String>,
}

/// The lines of `stream`, sent on a channel by a thread that ends with the stream.
fn forward(stream: impl Read + Send + 'static) -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

impl Peer {
    /// Starts `command` with stdin closed and both output streams piped.
    pub fn spawn(command: &mut Command) -> Result<Self, SpawnError> {
        let mut child = ChildGroup::spawn(
            command
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped()),
        )?;
        let pipes = child.child_mut();
        let (out, err) = (pipes.stdout.take(), pipes.stderr.take());
        Ok(Self {
            stdout: forward(out.expect("stdout is piped")),
            stderr: forward(err.expect("stderr is piped")),
            child,
        })
    }

    /// The process (to signal it).
    pub fn child(&self) -> &ChildGroup {
        &self.child
    }

    /// The process (to stop it).
    pub fn child_mut(&mut self) -> &mut ChildGroup {
        &mut self.child
    }

    fn lines(&self, stream: Stream) -> &Receiver<String> {
        match stream {
            Stream::Stdout => &self.stdout,
            Stream::Stderr => &self.stderr,
        }
    }

    /// Waits at most `timeout` for a line on `stream` that starts with `prefix`, and returns
    /// it; the lines before it are consumed.
    pub fn wait_for(
        &self,
        stream: Stream,
        prefix: &str,
        timeout: Duration,
    ) -> Result<String, WaitError> {
        let deadline = Instant::now() + timeout;
        let mut seen = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines(stream).recv_timeout(left) {
                Ok(line) if line.starts_with(prefix) => return Ok(line),
                Ok(line) => seen.push(line),
                Err(RecvTimeoutError::Timeout) => {
                    return Err(WaitError::Timeout {
                        stream,
                        prefix: prefix.to_string(),
                        timeout,
                        seen,
                    })
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(WaitError::Closed {
                        stream,
                        prefix: prefix.to_string(),
                        seen,
                    })
                }
            }
        }
    }

    /// Waits at most `timeout` for the peer to exit; then its unread lines.
    pub fn finish(mut self, timeout: Duration) -> Result<Finished, WaitError> {
        let status = self
            .child
            .wait_timeout(timeout)
            .map_err(WaitError::Wait)?
            .ok_or(WaitError::NoExit(timeout))?;
        // The group is gone, so the pipes are closed and the forwarding threads end.
        Ok(Finished {
            status,
            stdout: self.stdout.iter().collect(),
            stderr: self.stderr.iter().collect(),
        })
    }
}
