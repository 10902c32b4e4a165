//! A child process that never outlives its owner.
//!
//! A [`ChildGroup`] is a child started as the leader of a process group of its own, so that
//! whatever it starts goes with it: the viewer binary behind rerun's Python launcher, the
//! `telerun` behind `ip netns exec`, a browser behind node. Stopping it signals the whole
//! group; dropping it (a test's failed assertion, a bench's `?`, a panic's unwinding) stops it
//! the same way, so every path reaps it.
//!
//! The group lives as long as its leader: once the leader has exited, what it left in its
//! group is killed before the leader is reaped. The leader is looked at with
//! `waitid(…, WNOWAIT)`, which leaves it a zombie, so its pid (the group's id) cannot be given
//! to another process while the group is signalled.
//!
//! Why not `std::process::Child` alone: its `kill` and `Drop` reach the child only, never its
//! children, and `Drop` does not even do that. A process that leaves its group (`setsid`)
//! escapes this; `scripts/leftovers` finds such processes after a test run.

use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// How long [`Drop`] waits after SIGTERM before it sends SIGKILL.
const DROP_GRACE: Duration = Duration::from_secs(5);

/// How often a bounded wait looks at the leader.
const POLL: Duration = Duration::from_millis(10);

/// Why a child could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The program could not be executed (not found, not executable, out of processes).
    #[error("starting `{program}`: {source}")]
    Start {
        program: String,
        source: std::io::Error,
    },
}

/// A child process leading a process group of its own, stopped and reaped with everything in
/// its group on every path (see the module doc).
#[derive(Debug)]
pub struct ChildGroup {
    child: Child,
    /// The leader's exit status once it has been reaped (the group is then gone).
    status: Option<ExitStatus>,
}

impl ChildGroup {
    /// Starts `command` as the leader of a new process group.
    pub fn spawn(command: &mut Command) -> Result<Self, SpawnError> {
        use std::os::unix::process::CommandExt;
        let child = command
            .process_group(0)
            .spawn()
            .map_err(|source| SpawnError::Start {
                program: command.get_program().to_string_lossy().into_owned(),
                source,
            })?;
        Ok(Self {
            child,
            status: None,
        })
    }

    /// The leader, for its pipes (`stdin`, `stdout`, `stderr`).
    pub fn child_mut(&mut self) -> &mut Child {
        &mut self.child
    }

    /// Sends `signal` to the leader alone (e.g. SIGINT, for a clean stop that the leader
    /// passes on itself). Nothing once the leader has been reaped.
    pub fn signal_leader(&self, signal: libc::c_int) {
        if self.status.is_none() {
            // SAFETY: kill(2) on our own child, not yet reaped, so its pid is still ours.
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, signal);
            }
        }
    }

    /// Sends `signal` to every process of the group. Nothing once the leader has been reaped.
    pub fn signal_group(&self, signal: libc::c_int) {
        if self.status.is_none() {
            // SAFETY: killpg(2) on the group our unreaped child leads: the id cannot have
            // been reused.
            unsafe {
                libc::killpg(self.child.id() as libc::pid_t, signal);
            }
        }
    }

    /// The leader's exit status if it has exited (then the rest of its group has been killed
    /// and the leader reaped), `None` while it runs.
    pub fn try_wait(&mut self) -> std::io::Result<Option<ExitStatus>> {
        if self.status.is_some() {
            return Ok(self.status);
        }
        if !self.leader_exited(false)? {
            return Ok(None);
        }
        Ok(Some(self.reap()?))
    }

    /// Waits for the leader to exit, then kills the rest of its group and reaps it.
    pub fn wait(&mut self) -> std::io::Result<ExitStatus> {
        if let Some(status) = self.status {
            return Ok(status);
        }
        self.leader_exited(true)?;
        self.reap()
    }

    /// [`ChildGroup::wait`] for at most `timeout`: `None` if the leader still runs then.
    pub fn wait_timeout(&mut self, timeout: Duration) -> std::io::Result<Option<ExitStatus>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.try_wait()? {
                return Ok(Some(status));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(POLL);
        }
    }

    /// Stops the group: `signal` to every process of it, up to `grace` for the leader to exit,
    /// then SIGKILL; reaped either way.
    pub fn stop(&mut self, signal: libc::c_int, grace: Duration) -> std::io::Result<ExitStatus> {
        if let Some(status) = self.status {
            return Ok(status);
        }
        self.signal_group(signal);
        if let Some(status) = self.wait_timeout(grace)? {
            return Ok(status);
        }
        self.kill()
    }

    /// Kills every process of the group (SIGKILL) and reaps the leader.
    pub fn kill(&mut self) -> std::io::Result<ExitStatus> {
        self.signal_group(libc::SIGKILL);
        self.wait()
    }

    /// Whether the leader has exited, left unreaped (`waitid` with `WNOWAIT`); `block` waits
    /// for it.
    fn leader_exited(&self, block: bool) -> std::io::Result<bool> {
        let mut flags = libc::WEXITED | libc::WNOWAIT;
        if !block {
            flags |= libc::WNOHANG;
        }
        loop {
            // SAFETY: an all-zero siginfo_t is valid; waitid(2) fills it for our own child.
            let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
            // SAFETY: as above; P_PID with our child's pid.
            let rc = unsafe {
                libc::waitid(libc::P_PID, self.child.id() as libc::id_t, &mut info, flags)
            };
            if rc == 0 {
                // SAFETY: waitid filled `info`; si_pid is 0 when WNOHANG found no change.
                return Ok(unsafe { info.si_pid() } != 0);
            }
            let error = std::io::Error::last_os_error();
            if error.kind() != std::io::ErrorKind::Interrupted {
                return Err(error);
            }
        }
    }

    /// Kills what the exited leader left in its group, then reaps the leader.
    fn reap(&mut self) -> std::io::Result<ExitStatus> {
        self.signal_group(libc::SIGKILL);
        let status = self.child.wait()?;
        self.status = Some(status);
        Ok(status)
    }
}

impl Drop for ChildGroup {
    /// SIGTERM to the group (a telerun command stops cleanly on it, node closes its browser),
    /// SIGKILL after 5 s, reaped.
    fn drop(&mut self) {
        let _ = self.stop(libc::SIGTERM, DROP_GRACE);
    }
}
