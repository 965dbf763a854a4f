//! What a config fails with, and the one way a value is refused.

use crate::graph::GraphError;
use crate::problem::DataError;
use thiserror::Error;

/// A config that cannot be used. Each message names the key or file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// Not valid TOML, an unknown key, or a value of the wrong type; the
    /// message carries the line and the key.
    #[error("{0}")]
    Syntax(String),
    /// A value out of range or inconsistent with another.
    #[error("{key}: {message}")]
    Invalid { key: String, message: String },
    /// The graph cannot be used.
    // Not `#[from]`: that would also make the inner error the `source`, and
    // a report of the whole chain (`{:#}`) would print its message twice.
    #[error("graph: {0}")]
    Graph(GraphError),
    /// An input file's content is wrong.
    #[error("{0}")]
    Data(DataError),
    /// An input file cannot be read.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

impl From<GraphError> for ConfigError {
    fn from(e: GraphError) -> Self {
        ConfigError::Graph(e)
    }
}

impl From<DataError> for ConfigError {
    fn from(e: DataError) -> Self {
        ConfigError::Data(e)
    }
}

pub(super) fn invalid(key: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        message: message.into(),
    }
}
