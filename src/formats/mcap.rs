//! Recordings as MCAP files (the container of ROS 2 bags and Foxglove), written with the
//! official `mcap` crate: one channel per signal group, messages in ROS 2's CDR with `ros2msg`
//! schemas ([`super::ros2`]), one message per channel per loop tick, the message's sequence
//! number the row's index and its log and publish time the recording's start plus the loop
//! time (rounded to the ns). Chunks of up to [`CHUNK`] are zstd-compressed, each followed by
//! its message indexes: 16 uncompressed bytes a message, more than a third of the file, but
//! Foxglove's reader (`@mcap/core`'s indexed reader) refuses chunks without them
//! ([`Writing::Compact`] leaves them out, for archives).
//!
//! What else the file holds: the profile `ros2`; a metadata record `telerun.recording` (the
//! sidecar's keys: format, robot, rate, start, version, git revision); in each channel's
//! metadata its recording columns (`columns`, comma-separated) and the start (`t0_ns`), so the
//! file reads back into the CSV's columns without its sidecar; the robot and device
//! description files as attachments (`application/toml`).
//!
//! Written live ([`McapRecorder`] on a recording's writer thread), a chunk is closed and
//! flushed at least every [`FLUSH`]: a recorder killed mid-run leaves a file without its
//! summary that [`read_rows`] (and the `mcap` tools' recovery) reads up to its last whole chunk.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ::mcap::read::Options;
use ::mcap::records::MessageHeader;
use ::mcap::{Attachment, MessageStream, WriteOptions, Writer};

use super::ros2::{channels, Layout};
use super::Rows;
use crate::recording::{columns as recorder_columns, shape, Metadata};
use crate::table::ReadError;

/// The longest a live recording's messages wait before their chunk is written.
pub const FLUSH: Duration = Duration::from_secs(1);

/// The zstd level of a live recording: fast enough to keep up with the loop beside it.
pub const LIVE_LEVEL: u32 = 3;

/// The zstd level of an export: a file a tenth smaller than [`LIVE_LEVEL`]'s, at about 0.4
/// core-seconds per second of a 1 kHz hopper recording.
pub const EXPORT_LEVEL: u32 = 19;

/// The uncompressed size at which a chunk is closed (larger chunks compress better).
pub const CHUNK: u64 = 4 << 20;

/// Why an MCAP file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    /// The file exists and overwriting was not asked for.
    #[error("MCAP file")]
    Exists(#[from] crate::overwrite::Exists),
    /// The recording lacks a column a channel needs.
    #[error("{path}: no column `{column}` for {topic}", path = path.display())]
    MissingColumn {
        /// The file being written.
        path: std::path::PathBuf,
        /// The channel.
        topic: String,
        /// The column.
        column: String,
    },
    /// Creating or writing the file failed.
    #[error("{path}: {error}", path = path.display())]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// What the mcap writer or the file system said.
        error: String,
    },
}

/// An MCAP recording being written, row by row.
pub struct McapRecorder {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    channels: Vec<(u16, Layout)>,
    start_ns: u64,
    message: Vec<u8>,
    flush: Option<(Duration, Instant)>,
    /// Rows written.
    pub rows: u64,
}

/// How an MCAP file is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Writing {
    /// Live beside a running loop: zstd [`LIVE_LEVEL`], a chunk closed at least every
    /// [`FLUSH`], message indexes.
    Live,
    /// An export: zstd [`EXPORT_LEVEL`], chunks of [`CHUNK`], message indexes.
    Export,
    /// An export without message indexes: a third smaller, read by the `mcap` libraries'
    /// linear readers, rerun and telerun, but not by Foxglove's indexed reader.
    Compact,
}

impl McapRecorder {
    /// Creates `path` for rows of `metadata.columns`, the first row at `start_ns` (ns since
    /// the epoch), written as `writing` says. Refuses to overwrite unless `force`.
    pub fn create(
        path: &Path,
        metadata: &Metadata,
        start_ns: u64,
        writing: Writing,
        force: bool,
    ) -> Result<Self, McapError> {
        let live = writing == Writing::Live;
        let name = path.to_path_buf();
        let failed = |error: String| write_error(path, error);
        crate::overwrite::refuse(path, force)?;
        let layouts = channels(&metadata.columns)
            .into_iter()
            .map(|c| {
                let topic = c.topic.clone();
                Layout::new(c, &metadata.columns).map_err(|column| McapError::MissingColumn {
                    path: name.clone(),
                    topic,
                    column,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| failed(e.to_string()))?;
        }
        let file = File::create(path).map_err(|e| failed(e.to_string()))?;
        let mcap = |e: ::mcap::McapError| failed(e.to_string());
        let mut writer = WriteOptions::new()
            .profile("ros2")
            .library(concat!("telerun ", env!("CARGO_PKG_VERSION")))
            .compression(Some(::mcap::Compression::Zstd))
            .compression_level(if live { LIVE_LEVEL } else { EXPORT_LEVEL })
            .chunk_size(Some(CHUNK))
            .emit_message_indexes(writing != Writing::Compact)
            .create(BufWriter::new(file))
            .map_err(mcap)?;
        writer
            .write_metadata(&::mcap::records::Metadata {
                name: "telerun.recording".into(),
                metadata: sidecar_keys(metadata),
            })
            .map_err(mcap)?;
        for (source, text) in std::iter::once(&metadata.robot_file).chain(&metadata.device_files) {
            writer
                .attach(&Attachment {
                    log_time: start_ns,
                    create_time: start_ns,
                    name: source.clone(),
                    media_type: "application/toml".into(),
                    data: text.as_bytes().into(),
                })
                .map_err(mcap)?;
        }
        let mut channels = Vec::new();
        for layout in layouts {
            let c = &layout.channel;
            let schema = writer
                .add_schema(c.schema, "ros2msg", c.definition().as_bytes())
                .map_err(mcap)?;
            let columns: Vec<&str> = c.columns().map(String::as_str).collect();
            let meta = BTreeMap::from([
                ("columns".to_string(), columns.join(",")),
                ("t0_ns".to_string(), start_ns.to_string()),
            ]);
            let id = writer
                .add_channel(schema, &c.topic, "cdr", &meta)
                .map_err(mcap)?;
            channels.push((id, layout));
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels,
            start_ns,
            message: Vec::with_capacity(512),
            flush: live.then(|| (FLUSH, Instant::now())),
            rows: 0,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one row (the recording's columns, `t` first, s) as one message per channel.
    pub fn write(&mut self, row: &[f64]) -> Result<(), McapError> {
        let time = log_time(self.start_ns, row[0]);
        for (id, layout) in &self.channels {
            layout.encode(row, time, &mut self.message);
            let header = MessageHeader {
                channel_id: *id,
                sequence: self.rows as u32,
                log_time: time,
                publish_time: time,
            };
            self.writer
                .write_to_known_channel(&header, &self.message)
                .map_err(|e| write_error(&self.path, e))?;
        }
        self.rows += 1;
        self.flush_when_due()
    }

    /// Closes the chunk and flushes if the last flush is [`FLUSH`] old (live recordings only).
    pub fn flush_when_due(&mut self) -> Result<(), McapError> {
        if let Some((every, last)) = self.flush.as_mut() {
            if last.elapsed() >= *every {
                *last = Instant::now();
                return self.writer.flush().map_err(|e| write_error(&self.path, e));
            }
        }
        Ok(())
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<PathBuf, McapError> {
        self.writer
            .finish()
            .map_err(|e| write_error(&self.path, e))?;
        Ok(self.path)
    }
}

/// The write error of `path`.
fn write_error(path: &Path, error: impl std::fmt::Display) -> McapError {
    McapError::Write {
        path: path.to_path_buf(),
        error: error.to_string(),
    }
}

/// The log time of a row at loop time `t` (s) of a recording started at `start_ns`.
fn log_time(start_ns: u64, t: f64) -> u64 {
    start_ns.saturating_add((t.max(0.0) * 1e9).round() as u64)
}

/// The sidecar's scalar keys as MCAP metadata (the files go as attachments).
fn sidecar_keys(m: &Metadata) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("format".into(), m.format.clone()),
        ("robot".into(), m.robot.clone()),
        ("rate_hz".into(), m.rate_hz.to_string()),
        ("start_utc".into(), m.start_utc.clone()),
        ("telerun_version".into(), m.telerun_version.clone()),
        (
            "git_revision".into(),
            m.git_revision.clone().unwrap_or_default(),
        ),
    ])
}

/// Reads every row of the MCAP recording at `path`; rows every channel has a message for,
/// up to the last whole chunk of a cut file.
pub fn read_rows(path: &Path) -> Result<Rows, ReadError> {
    let bad = |message: String| ReadError::Format {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|error| ReadError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let stream = MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| bad(e.to_string()))?;
    let mut messages = Vec::new();
    let mut truncated = false;
    for m in stream {
        match m {
            Ok(m) => messages.push(m),
            // A cut file ends in a record that runs past its end; what came before it stands.
            Err(
                ::mcap::McapError::UnexpectedEof
                | ::mcap::McapError::UnexpectedEoc
                | ::mcap::McapError::BadChunkLength { .. }
                | ::mcap::McapError::RecordTooLarge { .. },
            ) if !messages.is_empty() => {
                truncated = true;
                break;
            }
            Err(e) => return Err(bad(e.to_string())),
        }
    }
    // telerun's channels, by their metadata; others (a camera merged in) are left out.
    let mut topics: Vec<(String, Vec<String>)> = Vec::new();
    let mut t0_ns = None;
    for m in &messages {
        let c = &m.channel;
        let (Some(columns), Some(t0)) = (c.metadata.get("columns"), c.metadata.get("t0_ns")) else {
            continue;
        };
        if !topics.iter().any(|(t, _)| *t == c.topic) {
            let t0: u64 = t0
                .parse()
                .map_err(|_| bad(format!("channel {}: `t0_ns` is not a number", c.topic)))?;
            t0_ns.get_or_insert(t0);
            topics.push((
                c.topic.clone(),
                columns.split(',').map(String::from).collect(),
            ));
        }
    }
    if topics.is_empty() {
        return Err(bad(
            "no channel of telerun's (with `columns` and `t0_ns`)".into()
        ));
    }
    let t0_ns = t0_ns.unwrap_or(0);
    let columns = in_csv_order(topics.iter().flat_map(|(_, c)| c.clone()).collect());
    let layouts: Vec<Layout> = channels(&columns)
        .into_iter()
        .filter(|c| topics.iter().any(|(t, _)| *t == c.topic))
        .map(|c| Layout::new(c, &columns).map_err(|c| bad(format!("no column `{c}`"))))
        .collect::<Result<_, _>>()?;
    // Row k is each channel's k-th message (the writer sends one per channel per row, in
    // order), whatever their sequence numbers say.
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut counts = vec![0usize; layouts.len()];
    for m in &messages {
        let Some(k) = layouts
            .iter()
            .position(|l| l.channel.topic == m.channel.topic)
        else {
            continue;
        };
        let row = counts[k];
        if row == rows.len() {
            rows.push(vec![f64::NAN; columns.len()]);
        }
        rows[row][0] = m.log_time.saturating_sub(t0_ns) as f64 / 1e9;
        layouts[k]
            .decode(&m.data, &mut rows[row])
            .map_err(|e| bad(format!("{} message {row}: {e}", m.channel.topic)))?;
        counts[k] += 1;
    }
    let whole = counts.iter().copied().min().unwrap_or(0);
    truncated |= rows.len() > whole;
    rows.truncate(whole);
    Ok(Rows {
        columns,
        rows,
        truncated,
    })
}

/// `t` and the channels' `columns`, in the order of the recorder's CSV when they are its
/// (`crate::recording::columns`), else in the channels' order.
fn in_csv_order(columns: Vec<String>) -> Vec<String> {
    let csv = recorder_columns(shape(&columns));
    let mut sorted = columns.clone();
    sorted.push("t".into());
    sorted.sort();
    let mut theirs = csv.clone();
    theirs.sort();
    if sorted == theirs {
        csv
    } else {
        std::iter::once("t".to_string()).chain(columns).collect()
    }
}
