//! The hub's jobs (a fit, a replay, a study) and who runs them: worker threads in `serve`
//! ([`Threads`]), the calling thread in tests ([`Inline`]: the job is done when the request
//! that started it returns, so a test needs no deadline). Either way the result comes back
//! through the hub's channel and goes out at its next `poll`.

use crate::server::protocol::ServerMessage;

/// The jobs the hub runs, one at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobKind {
    /// A fit of a recording.
    Fit,
    /// A replay of a trajectory.
    Replay,
    /// An optimisation study.
    Optimize,
}

impl JobKind {
    /// Its name on the wire (`state.busy`, an error's `re`): the request that starts it.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Fit => "fit",
            Self::Replay => "replay",
            Self::Optimize => "optimize",
        }
    }
}

/// A finished job, from whoever ran it.
pub(super) struct JobDone {
    /// The client that asked for it.
    pub client: u64,
    /// What it was.
    pub kind: JobKind,
    /// Its message for everyone, or why it failed.
    pub result: Result<ServerMessage, String>,
}

/// A job as the hub hands it over: it reports its own result.
pub type Job = Box<dyn FnOnce() + Send>;

/// Runs the hub's jobs.
pub trait JobRunner: Send {
    /// Runs `job` (of `kind`), now or on a thread of its own.
    ///
    /// # Errors
    /// The worker thread could not be started.
    fn run(&self, kind: JobKind, job: Job) -> std::io::Result<()>;
}

/// Each job on a worker thread of its own (`serve`: the loop and the page never wait for one).
#[derive(Debug, Clone, Copy, Default)]
pub struct Threads;

impl JobRunner for Threads {
    fn run(&self, kind: JobKind, job: Job) -> std::io::Result<()> {
        std::thread::Builder::new()
            .name(format!("telerun-{}", kind.as_str()))
            .spawn(job)
            .map(drop)
    }
}

/// Each job on the calling thread, done before `run` returns (tests: never in `serve`, whose
/// hub must answer while a study runs for minutes).
#[derive(Debug, Clone, Copy, Default)]
pub struct Inline;

impl JobRunner for Inline {
    fn run(&self, _: JobKind, job: Job) -> std::io::Result<()> {
        job();
        Ok(())
    }
}
