//! A tolerant reader of recording CSV files: a header row of column names, then rows of
//! numbers. A last row without its newline (a recorder killed mid-write) is dropped and
//! reported in [`Columns::truncated`]; any other bad value is an error naming the line and
//! column. Files
//! from other tools read the same way: only the wanted columns must exist. A leaf: a
//! recording in another format (MCAP, a LeRobot episode) is opened by `crate::formats::open`,
//! which stands on this.

use std::path::{Path, PathBuf};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("{}: cannot read: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// A wanted column is not in the header.
    #[error("{}: no column `{column}` in the header", path.display())]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
    },
    /// A value is not a number.
    #[error("{}: line {line}, column `{column}`: `{text}` is not a number", path.display())]
    BadValue {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The column.
        column: String,
        /// What stood there.
        text: String,
    },
    /// The file is not a recording of its kind (an MCAP file telerun cannot read).
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The file has a header but no whole row.
    #[error("{}: no data rows", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// The wanted columns of a recording, in the order asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// One vector per wanted column, all of the same length.
    pub columns: Vec<Vec<f64>>,
    /// Whether a cut last row was dropped.
    pub truncated: bool,
}

impl Columns {
    /// The column names of the CSV file at `path` (its first line).
    pub fn header(path: &Path) -> Result<Vec<String>, ReadError> {
        use std::io::BufRead as _;
        let io = |error| ReadError::Io {
            path: path.to_path_buf(),
            error,
        };
        let mut line = String::new();
        std::io::BufReader::new(std::fs::File::open(path).map_err(io)?)
            .read_line(&mut line)
            .map_err(io)?;
        Ok(line
            .trim_end()
            .split(',')
            .map(|c| c.trim().to_string())
            .collect())
    }

    /// Reads the columns `wanted` of the CSV file at `path`.
    pub fn read(path: &Path, wanted: &[&str]) -> Result<Self, ReadError> {
        let text = std::fs::read_to_string(path).map_err(|error| ReadError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(path, &text, wanted)
    }

    /// The column names of CSV `text` (its first line).
    pub fn header_in(text: &str) -> Vec<String> {
        text.lines()
            .next()
            .map(|h| split_header(h).map(str::to_string).collect())
            .unwrap_or_default()
    }

    /// Parses CSV `text`, the file `path`'s (which errors name).
    pub fn parse(path: &Path, text: &str, wanted: &[&str]) -> Result<Self, ReadError> {
        let mut lines = text.lines().enumerate();
        let header: Vec<&str> = lines
            .next()
            .map(|(_, h)| split_header(h).collect())
            .unwrap_or_default();
        let index = positions(path, &header, wanted)?;
        let ends_cleanly = text.ends_with('\n');
        let rows: Vec<(usize, &str)> = lines.filter(|(_, l)| !l.trim().is_empty()).collect();
        let mut columns = vec![Vec::with_capacity(rows.len()); wanted.len()];
        let mut truncated = false;
        for (k, (line, row)) in rows.iter().enumerate() {
            // The recorder ends every row with a newline: a last row without one was cut.
            if k + 1 == rows.len() && !ends_cleanly {
                truncated = true;
                continue;
            }
            let fields: Vec<&str> = row.split(',').map(str::trim).collect();
            for (column, &i) in columns.iter_mut().zip(&index) {
                let text = fields.get(i).copied().unwrap_or("");
                let value = text.parse::<f64>().map_err(|_| ReadError::BadValue {
                    path: path.to_path_buf(),
                    line: line + 1,
                    column: header[i].to_string(),
                    text: text.to_string(),
                })?;
                column.push(value);
            }
        }
        if columns.first().is_none_or(Vec::is_empty) {
            return Err(ReadError::Empty {
                path: path.to_path_buf(),
            });
        }
        Ok(Self { columns, truncated })
    }
}

/// Where each of the columns `wanted` stands in `header` (of the file `path`); the first
/// missing one is the error.
pub fn positions(
    path: &Path,
    header: &[impl AsRef<str>],
    wanted: &[&str],
) -> Result<Vec<usize>, ReadError> {
    wanted
        .iter()
        .map(|w| {
            header
                .iter()
                .position(|h| h.as_ref() == *w)
                .ok_or_else(|| ReadError::MissingColumn {
                    path: path.to_path_buf(),
                    column: (*w).to_string(),
                })
        })
        .collect()
}

/// A header line's column names.
fn split_header(line: &str) -> impl Iterator<Item = &str> {
    line.trim_end_matches(['\r', '\n'])
        .split(',')
        .map(str::trim)
}
