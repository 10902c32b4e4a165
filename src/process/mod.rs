//! Other processes, started and stopped so that none outlives its owner: the bench's peers
//! (device emulators, relays, servers) and the tests', and the hosts they run on.
//!
//! - [`child`]: a child leading a process group of its own, stopped and reaped with
//!   everything in it on every path ([`ChildGroup`]).
//! - [`peer`]: such a child with its output lines on channels, and bounded waits for its
//!   readiness line and its exit ([`Peer`]).
//! - [`netns`]: two network namespaces joined by a veth pair, a robot's host and an
//!   operator's on one machine ([`netns::Hosts`]).

pub mod child;
pub mod netns;
pub mod peer;

pub use child::{ChildGroup, SpawnError};
pub use peer::{Finished, Peer, Stream, WaitError};
