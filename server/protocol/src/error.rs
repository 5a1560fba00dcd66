//! Errors as sent in `reply_err`: a stable code and a message for people.

use serde::{Deserialize, Serialize};

/// Stable error codes. Never renumber; add new ones at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u16)]
pub enum ErrorCode {
    /// The payload is not a valid request of that operation.
    Malformed = 1,
    /// The request's protocol version differs from the server's.
    VersionMismatch = 2,
    /// No environment handle of that number (closed, freed, or never made).
    UnknownHandle = 3,
    /// Actions of the wrong shape, or NaN/inf in them.
    BadAction = 4,
    /// The scenario is unknown or invalid (unknown key, bad value).
    BadScenario = 5,
    /// The payload exceeds the size limit.
    TooLarge = 6,
    /// Autoreset is disabled and an ended env was stepped.
    NeedsReset = 7,
    /// A limit was exceeded (envs per handle, handles per server).
    Limit = 8,
    /// A bug in the server.
    Internal = 9,
    /// Seeds or reset mask of the wrong length.
    BadReset = 10,
}

impl ErrorCode {
    /// The stable name, as the Python client names its exceptions.
    pub fn name(self) -> &'static str {
        match self {
            ErrorCode::Malformed => "malformed",
            ErrorCode::VersionMismatch => "version_mismatch",
            ErrorCode::UnknownHandle => "unknown_handle",
            ErrorCode::BadAction => "bad_action",
            ErrorCode::BadScenario => "bad_scenario",
            ErrorCode::TooLarge => "too_large",
            ErrorCode::NeedsReset => "needs_reset",
            ErrorCode::Limit => "limit",
            ErrorCode::Internal => "internal",
            ErrorCode::BadReset => "bad_reset",
        }
    }
}

/// The payload of an error reply. The code is a u16 so that clients decode it without
/// knowing every variant.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorReply {
    /// An [`ErrorCode`] as its number.
    pub code: u16,
    /// What went wrong, naming the problem.
    pub message: String,
}

impl ErrorReply {
    /// An error reply of `code`.
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        Self { code: code as u16, message: message.into() }
    }
}
