//! Refusing to overwrite: a file or folder that telerun would write is refused when it exists,
//! unless the user asked for it (`--force`). Every refusal is one error, [`Exists`], carried as
//! the source in the chain of whichever operation refused, so that a program can match it
//! wherever it came from (and the CLI can say `--force`).

use std::path::{Path, PathBuf};

/// A file or folder exists and overwriting it was not asked for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: exists", path.display())]
pub struct Exists {
    /// The file or folder.
    pub path: PathBuf,
}

/// `Ok` unless `path` exists and `force` is not given.
pub fn refuse(path: &Path, force: bool) -> Result<(), Exists> {
    if force || !path.exists() {
        return Ok(());
    }
    Err(Exists {
        path: path.to_path_buf(),
    })
}
