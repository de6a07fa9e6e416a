//! The configuration's error: which key, which value, which rule; for a file
//! that does not parse, the file and the position (never its contents).

use std::fmt;
use std::path::{Path, PathBuf};

/// Everything that can be wrong with a configuration.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigError {
    /// A file could not be read.
    Read {
        /// The config key that names the file (`--config`, `params.file` …).
        key: String,
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// A TOML file is malformed, or a key or value does not fit the schema.
    Parse {
        path: PathBuf,
        /// 1-based line and column of the offending text (0 = unknown).
        line: usize,
        column: usize,
        /// What is wrong (no excerpt of the file).
        message: String,
    },
    /// A value breaks a rule.
    Invalid {
        /// Dotted key, e.g. `rt.period_us`.
        key: String,
        /// The offending value as written (or a short description).
        value: String,
        /// What is expected.
        rule: String,
    },
}

impl ConfigError {
    /// An [`ConfigError::Invalid`].
    pub fn invalid(
        key: impl Into<String>,
        value: impl fmt::Display,
        rule: impl Into<String>,
    ) -> Self {
        ConfigError::Invalid {
            key: key.into(),
            value: value.to_string(),
            rule: rule.into(),
        }
    }

    /// A [`ConfigError::Parse`] at the position of `e` in `src`.
    pub fn parse(path: &Path, src: &str, e: &toml::de::Error) -> Self {
        let (line, column) = e.span().map_or((0, 0), |s| line_column(src, s.start));
        ConfigError::Parse {
            path: path.to_path_buf(),
            line,
            column,
            message: e.message().trim_end().replace('\n', " "),
        }
    }

    /// A [`ConfigError::Read`].
    pub fn read(key: impl Into<String>, path: &Path, e: &std::io::Error) -> Self {
        ConfigError::Read {
            key: key.into(),
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    }

    /// A settings type's own check (`validate()`), under `section`.
    pub fn from_control(section: &str, e: rf_control::ControlError) -> Self {
        use rf_control::ControlError as C;
        match e {
            C::InvalidConfig { field, value, rule } => Self::invalid(
                format!("{section}.{field}"),
                value,
                format!("must be {rule}"),
            ),
            C::Mpc(mpc_core::MpcError::InvalidConfig { field, value, rule }) => Self::invalid(
                format!("{section}.{field}"),
                value,
                format!("must be {rule}"),
            ),
            other => Self::invalid(section, "", other.to_string()),
        }
    }

    /// The dotted key (or the file) the error is about.
    pub fn key(&self) -> String {
        match self {
            ConfigError::Read { key, .. } | ConfigError::Invalid { key, .. } => key.clone(),
            ConfigError::Parse { path, .. } => path.display().to_string(),
        }
    }
}

/// 1-based line and column (in characters) of byte offset `at` in `src`.
fn line_column(src: &str, at: usize) -> (usize, usize) {
    let before = &src[..at.min(src.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Read { key, path, reason } => {
                write!(
                    f,
                    "invalid config: {key}: cannot read {}: {reason}",
                    path.display()
                )
            }
            ConfigError::Parse {
                path,
                line,
                column,
                message,
            } => write!(f, "{}:{line}:{column}: {message}", path.display()),
            ConfigError::Invalid { key, value, rule } => {
                write!(f, "invalid config: {key} = {value}: {rule}")
            }
        }
    }
}

impl std::error::Error for ConfigError {}

/// Shorthand for an `Err(ConfigError::Invalid)`.
pub(crate) fn err<T>(key: &str, value: impl fmt::Display, rule: &str) -> Result<T, ConfigError> {
    Err(ConfigError::invalid(key, value, rule))
}

/// Checks that `v` is finite and > 0.
pub(crate) fn check_pos(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        err(key, v, "must be finite and > 0")
    }
}
