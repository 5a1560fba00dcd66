//! Errors as sent in `reply_err`: a stable code and a message for people.

use serde::{Deserialize, Serialize};

use crate::ErrorCode;

/// The payload of an error reply. The code is a u16 so that clients decode it without
/// knowing every variant.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorReply {
    /// An [`ErrorCode`] as its number.
    pub code: u16,
    /// What went wrong, naming the problem.
    pub message: String,
}

/// Longest error message sent, bytes. Messages quote the bad input to name it, and that input
/// may be megabytes: the cap keeps an error reply from costing more than the request.
pub const MAX_ERROR_MESSAGE_BYTES: usize = 2048;

impl ErrorReply {
    /// An error reply of `code`, its message cut to [`MAX_ERROR_MESSAGE_BYTES`].
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        Self { code: code as u16, message: truncate(message.into(), MAX_ERROR_MESSAGE_BYTES) }
    }
}

/// `s` cut to at most `max` bytes at a character boundary, saying how much was cut.
pub fn truncate(mut s: String, max: usize) -> String {
    if s.len() <= max {
        return s;
    }
    let total = s.len();
    // Room for the note, so the result stays within `max`.
    let mut end = max.saturating_sub(40);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    s.truncate(end);
    s.push_str(&format!("... ({} bytes cut)", total - end));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_messages_are_cut_at_a_character_boundary_and_say_so() {
        let long = "é".repeat(10_000);
        let e = ErrorReply::new(ErrorCode::BadScenario, long);
        assert!(e.message.len() <= MAX_ERROR_MESSAGE_BYTES, "{}", e.message.len());
        assert!(e.message.ends_with("bytes cut)"), "{}", &e.message[e.message.len() - 40..]);
        assert_eq!(ErrorReply::new(ErrorCode::BadScenario, "short").message, "short");
    }
}
