//! Why a call failed: transport errors, timeouts, and the server's problem documents.

use std::time::Duration;
use uplift_api::ProblemBody;

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The base URL or a path is not usable.
    #[error("invalid URL: {0}")]
    Url(String),
    /// No connection (after the retries).
    #[error("cannot reach the server: {0}")]
    Connect(String),
    /// No answer within the timeout.
    #[error("no answer within {0:?}")]
    Timeout(Duration),
    /// The server answered with a problem document.
    #[error("{} {}: {}", .0.status, .0.slug(), .0.detail)]
    Problem(Box<ProblemBody>),
    /// The server answered with an unexpected status and no problem document.
    #[error("HTTP {status}: {body}")]
    Status {
        /// Status code.
        status: u16,
        /// Start of the body.
        body: String,
    },
    /// The answer does not parse.
    #[error("cannot read the answer: {0}")]
    Decode(String),
    /// A local file could not be read or written.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl Error {
    /// The problem document, when the server sent one.
    pub fn problem(&self) -> Option<&ProblemBody> {
        match self {
            Error::Problem(p) => Some(p.as_ref()),
            _ => None,
        }
    }
}
