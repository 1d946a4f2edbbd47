//! The crate's one error type. Every variant names what went wrong and, where it can, the file it
//! concerns and how to fix it; the binary prints it as one line and exits with status 2.

use std::path::PathBuf;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in surfmap.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written. (The OS error is part of the message, not a
    /// `source`, so that the CLI's `{:#}` chain does not print it twice.)
    #[error("{}: {error}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating-system error.
        error: std::io::Error,
    },
    /// A file was read but its content is wrong (format, size, bit depth, missing key, ...).
    #[error("{}: {message}", path.display())]
    InvalidFile {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong with it, and how to fix it where possible.
        message: String,
    },
    /// An argument or in-memory input is out of range or inconsistent.
    #[error("{0}")]
    InvalidInput(String),
    /// Light calibration found no usable highlight or plane.
    #[error("light calibration failed: {0}")]
    Calibration(String),
    /// A robot description or kinematic query is wrong (unknown link or joint, no chain, ...).
    #[error("robot: {0}")]
    Robot(String),
    /// A ROS 2 log could not be decoded.
    #[error("{}: {message}", path.display())]
    Log {
        /// The log file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A classifier model is wrong for the task (other feature kind, other classes, ...).
    #[error("model: {0}")]
    Model(String),
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error: source,
        }
    }

    /// An [`Error::InvalidFile`] for `path`.
    pub fn invalid_file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::InvalidFile {
            path: path.into(),
            message: message.into(),
        }
    }
}
