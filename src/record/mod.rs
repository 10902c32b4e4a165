//! Recordings: the recorder that writes the loop's samples (CSV + JSON sidecar), the rerun
//! stream (the `.rrd` beside them, and live viewers) and the [`Outputs`](outputs::Outputs) that
//! feeds both. The tolerant reader of CSV files is `crate::table`.

pub mod outputs;
pub mod recorder;
pub mod rerun_stream;
