//! Recordings: the recorder that writes the loop's samples (CSV + JSON sidecar) and the
//! tolerant reader of such files.

pub mod csv;
pub mod recorder;
