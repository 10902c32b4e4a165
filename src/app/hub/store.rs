//! The hub's files: `DIR/recordings/*.csv`, `DIR/trajectories/*.json` and `DIR/studies/`.
//! A client names a file only by a plain name from the lists the hub sends; anything else (a
//! path, another extension, a file not there) is refused before a job starts.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use super::{refused, HubError};
use crate::server::protocol::ServerMessage;

/// The folder the hub keeps its files in.
#[derive(Debug, Clone)]
pub struct Store {
    dir: PathBuf,
}

impl Store {
    /// The store in `dir`.
    pub fn new(dir: PathBuf) -> Self {
        Self { dir }
    }

    /// `DIR/name` (made by [`Store::folder`] when a file is written there).
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// `DIR/name`, made if missing.
    pub fn folder(&self, name: &str) -> Result<PathBuf, HubError> {
        let dir = self.path(name);
        std::fs::create_dir_all(&dir).map_err(|error| HubError::Io {
            path: dir.clone(),
            error,
        })?;
        Ok(dir)
    }

    /// The file a request names in `DIR/folder` (checked to be a plain `*.ext` there), or the
    /// newest one; `missing` says what to do when there is none.
    pub fn chosen(
        &self,
        folder: &str,
        ext: &str,
        name: Option<String>,
        missing: &'static str,
    ) -> Result<(String, PathBuf), HubError> {
        let dir = self.path(folder);
        let name = match name {
            Some(name) => name,
            None => newest(&dir, ext).ok_or_else(|| refused(missing))?,
        };
        let path = within(&dir, &name, ext)?;
        Ok((name, path))
    }

    /// The trajectory named, or the newest one.
    pub fn chosen_trajectory(&self, name: Option<String>) -> Result<(String, PathBuf), HubError> {
        self.chosen(
            "trajectories",
            "json",
            name,
            "no trajectory yet: fit a recording first",
        )
    }

    /// The recordings and trajectories, oldest first.
    pub fn lists(&self) -> ServerMessage {
        let list = |folder: &str, ext: &str| {
            let mut files = listing(&self.path(folder), ext);
            files.sort_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.cmp(&b.0)));
            files.into_iter().map(|(name, _)| name).collect::<Vec<_>>()
        };
        ServerMessage::Lists {
            recordings: list("recordings", "csv"),
            trajectories: list("trajectories", "json"),
        }
    }
}

/// A listed file's name without its extension (names are checked plain file names).
pub fn stem(name: &str) -> String {
    Path::new(name)
        .file_stem()
        .map_or_else(|| name.to_string(), |s| s.to_string_lossy().into_owned())
}

/// The last component of `path`, as the lists name it.
pub fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Files `*.ext` in `dir` with their modification times.
fn listing(dir: &Path, ext: &str) -> Vec<(String, SystemTime)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == ext))
        .filter_map(|e| {
            let modified = e.metadata().and_then(|m| m.modified()).ok()?;
            Some((e.file_name().to_string_lossy().into_owned(), modified))
        })
        .collect()
}

/// The newest `*.ext` in `dir`, if any.
fn newest(dir: &Path, ext: &str) -> Option<String> {
    listing(dir, ext)
        .into_iter()
        .max_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.cmp(&b.0)))
        .map(|(name, _)| name)
}

/// `dir/name`, refusing names that are not a plain `*.ext` file name in `dir`.
fn within(dir: &Path, name: &str, ext: &str) -> Result<PathBuf, HubError> {
    let plain = Path::new(name)
        .file_name()
        .is_some_and(|n| n == OsStr::new(name));
    if !plain || !name.ends_with(&format!(".{ext}")) {
        return Err(refused(format!(
            "`{name}`: give a .{ext} file name from the list"
        )));
    }
    let path = dir.join(name);
    if !path.is_file() {
        return Err(refused(format!(
            "`{name}`: no such file in {}",
            dir.display()
        )));
    }
    Ok(path)
}
