//! Recordings: the recorder that writes the loop's samples (CSV + JSON sidecar), the rerun
//! stream (the `.rrd` beside them, and live viewers), the [`Outputs`](outputs::Outputs) that
//! feeds both, and the tolerant reader of CSV files.

pub mod csv;
pub mod outputs;
pub mod recorder;
pub mod rerun_stream;
