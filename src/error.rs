//! Library error type: every variant names what was wrong and where.

use std::path::PathBuf;

/// Result alias for the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Errors raised by the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration file (scenario, profile, method config) could not be parsed.
    #[error("{file}: {message}")]
    Config {
        /// File that was being read.
        file: PathBuf,
        /// Parser message, including line, column and field where known.
        message: String,
    },
    /// A configuration value is syntactically valid but impossible.
    #[error("{context}: field `{field}`: {message}")]
    InvalidParameter {
        /// Where the value came from (file name or section).
        context: String,
        /// Dotted field path.
        field: String,
        /// Why it is rejected.
        message: String,
    },
    /// A data file (CSV or Parquet) holds bad data.
    #[error("{file}: {message}")]
    Data {
        /// Data file.
        file: PathBuf,
        /// What is wrong, naming the column and row where known.
        message: String,
    },
    /// Input signal or trajectory cannot be processed.
    #[error("{0}")]
    Input(String),
    /// An input file is missing, unreadable or not UTF-8 text: bad input.
    #[error("{path}: cannot read: {cause}")]
    Unreadable {
        /// The input file.
        path: PathBuf,
        /// The operating system's reason (not a `source`, so it is printed once).
        cause: std::io::Error,
    },
    /// Filesystem error while writing (or reading back what insbench wrote), with the path involved.
    #[error("{path}: {cause}")]
    Io {
        /// Path being read or written.
        path: PathBuf,
        /// The operating system's reason (not a `source`, so it is printed once).
        cause: std::io::Error,
    },
    /// A failure of the machine or of insbench itself, not of the input (thread pool, font, FFT plan).
    #[error("internal error: {0}")]
    Internal(String),
    /// Parquet or Arrow failure.
    #[error("{path}: {message}")]
    Parquet {
        /// File being read or written.
        path: PathBuf,
        /// Underlying message.
        message: String,
    },
}

impl Error {
    /// Shorthand for an [`Error::InvalidParameter`].
    pub fn invalid(
        context: impl Into<String>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter {
            context: context.into(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// Wrap an I/O error with its path.
    pub fn io(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause,
        }
    }

    /// An input file that could not be read (missing, unreadable, not UTF-8).
    pub fn read(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Unreadable {
            path: path.into(),
            cause,
        }
    }

    /// Whether the error is the input's fault: the one rule behind exit code 2.
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Config { .. }
            | Error::InvalidParameter { .. }
            | Error::Data { .. }
            | Error::Input(_)
            | Error::Unreadable { .. } => true,
            Error::Io { .. } | Error::Parquet { .. } | Error::Internal(_) => false,
        }
    }
}

/// Turn a toml error into "line L, column C: message" with the offending line quoted.
pub fn describe_toml_error(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().to_string();
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            let src = text.lines().nth(line - 1).unwrap_or("").trim();
            format!("line {line}, column {col}: {msg}\n    | {src}")
        }
        None => msg,
    }
}
