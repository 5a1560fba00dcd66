//! quadzen's wire protocol: message types, their bincode encoding, key expressions and error
//! codes. `docs/protocol.md` gives the byte layout; the Python client's `_wire.py` mirrors it,
//! and golden vectors in `tests/vectors/` keep the two in step.
//!
//! Encoding: bincode 2 with fixed-width little-endian integers, so arrays sit at known offsets
//! (`Vec<f32>` is a u64 length then the values) and Python reads them with `numpy.frombuffer`.
//! Decoding enforces [`MAX_MESSAGE_BYTES`].

mod codec;
mod error;
mod keys;
mod messages;

pub use codec::{DecodeError, MAX_MESSAGE_BYTES, decode, decode_request, encode};
pub use error::{ErrorCode, ErrorReply};
pub use keys::{Operation, client_token_key, clients_key, operation_key};
pub use messages::{
    BatchReply, BatchReplyRef, CloseReply, CloseRequest, Hello, HelloReply, MakeReply, MakeRequest, ResetRequest,
    SpaceSpec, StepRequest,
};

/// The protocol version. Every request carries it first; the server refuses other versions.
/// Version 2 added `BatchReply::command`.
pub const PROTOCOL_VERSION: u32 = 2;
