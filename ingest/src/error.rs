//! One error type for every reader: it always names the file.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct Error {
    pub path: PathBuf,
    pub kind: ErrorKind,
}

#[derive(Debug, thiserror::Error)]
pub enum ErrorKind {
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    #[error("empty file")]
    Empty,
    #[error("not a valid {format} file: {detail}")]
    Malformed {
        format: &'static str,
        detail: String,
    },
    #[error("corrupt: {0}")]
    Corrupt(String),
    #[error("unsupported: {0}")]
    Unsupported(String),
    #[error("refusing {0:?}: the path leaves the input folder")]
    EscapingPath(String),
    /// Raised by the consumer of a point stream (e.g. a failed write).
    #[error("{0}")]
    Consumer(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn new(path: impl AsRef<Path>, kind: ErrorKind) -> Self {
        Self {
            path: path.as_ref().to_path_buf(),
            kind,
        }
    }

    pub fn malformed(
        path: impl AsRef<Path>,
        format: &'static str,
        detail: impl Into<String>,
    ) -> Self {
        Self::new(
            path,
            ErrorKind::Malformed {
                format,
                detail: detail.into(),
            },
        )
    }

    pub fn io(path: impl AsRef<Path>, e: std::io::Error) -> Self {
        Self::new(path, ErrorKind::Io(e))
    }
}
