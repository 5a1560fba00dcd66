//! bincode 2 configuration and the size-limited decoder.

use bincode::config::{Configuration, Fixint, Limit, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::PROTOCOL_VERSION;

/// Largest request accepted, bytes. The largest legitimate requests are a step of 4096 envs
/// (64 KiB of actions) and a make with an inline scenario; 1 MiB holds both many times over, and
/// a forged length cannot force a larger allocation. The server sets Zenoh's own receive limit
/// just above it, so nothing bigger is even reassembled.
pub const MAX_REQUEST_BYTES: usize = 1 << 20;

type Config = Configuration<LittleEndian, Fixint, Limit<MAX_REQUEST_BYTES>>;

fn config() -> Config {
    bincode::config::standard().with_little_endian().with_fixed_int_encoding().with_limit::<MAX_REQUEST_BYTES>()
}

/// A payload that could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// Larger than [`MAX_REQUEST_BYTES`].
    #[error("payload of {0} bytes exceeds the limit of {MAX_REQUEST_BYTES} bytes")]
    TooLarge(usize),
    /// A length inside the payload claims more than [`MAX_REQUEST_BYTES`] (a forged or
    /// corrupt length); nothing was allocated for it.
    #[error("a length in the payload exceeds the limit of {MAX_REQUEST_BYTES} bytes")]
    DeclaredTooLarge,
    /// The payload ends before the message does: truncated, or a length field claims more
    /// than was sent.
    #[error(
        "malformed {what}: the payload of {len} bytes ends {missing} bytes early (truncated, or a length field claims more than was sent)"
    )]
    Truncated {
        /// The expected message type.
        what: &'static str,
        /// Bytes received.
        len: usize,
        /// Bytes missing at the point decoding stopped.
        missing: usize,
    },
    /// Shorter than the 4-byte version prefix.
    #[error("payload of {0} bytes is too short to hold the protocol version")]
    TooShort(usize),
    /// The request's protocol version is not ours.
    #[error("protocol version mismatch: request has version {got}, this server speaks version {PROTOCOL_VERSION}")]
    Version {
        /// The version in the request.
        got: u32,
    },
    /// Not a valid message of the expected type.
    #[error("malformed {what}: {source}")]
    Malformed {
        /// The expected message type.
        what: &'static str,
        /// bincode's reason.
        #[source]
        source: bincode::error::DecodeError,
    },
    /// Bytes left over after the message.
    #[error("malformed {what}: {extra} trailing bytes")]
    Trailing {
        /// The expected message type.
        what: &'static str,
        /// How many.
        extra: usize,
    },
}

/// Encodes a message.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    // Encoding our own types into a Vec cannot fail except beyond the size limit, which no
    // reply reaches; an empty payload then decodes as malformed on the other side.
    bincode::serde::encode_to_vec(msg, config()).unwrap_or_default()
}

/// Decodes a whole message of type `T`.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let what = std::any::type_name::<T>().rsplit("::").next().unwrap_or("message");
    if bytes.len() > MAX_REQUEST_BYTES {
        return Err(DecodeError::TooLarge(bytes.len()));
    }
    let (msg, used) = bincode::serde::decode_from_slice(bytes, config()).map_err(|source| match source {
        bincode::error::DecodeError::LimitExceeded => DecodeError::DeclaredTooLarge,
        bincode::error::DecodeError::UnexpectedEnd { additional } => {
            DecodeError::Truncated { what, len: bytes.len(), missing: additional }
        }
        source => DecodeError::Malformed { what, source },
    })?;
    if used != bytes.len() {
        return Err(DecodeError::Trailing { what, extra: bytes.len() - used });
    }
    Ok(msg)
}

/// Decodes a request after checking its leading protocol version.
pub fn decode_request<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let head: [u8; 4] = bytes.get(..4).and_then(|b| b.try_into().ok()).ok_or(DecodeError::TooShort(bytes.len()))?;
    let got = u32::from_le_bytes(head);
    if got != PROTOCOL_VERSION {
        return Err(DecodeError::Version { got });
    }
    decode(bytes)
}
