//! quadzen's wire protocol: message types, their bincode encoding, key expressions and error
//! codes. `docs/protocol.md` gives the byte layout; the Python client's `_wire.py` mirrors it,
//! and golden vectors in `tests/vectors/` keep the two in step.
//!
//! Encoding: bincode 2 with fixed-width little-endian integers, so arrays sit at known offsets
//! (`Vec<f32>` is a u64 length then the values) and Python reads them with `numpy.frombuffer`.
//! Decoding enforces [`MAX_REQUEST_BYTES`].

mod codec;
mod codes;
mod discovery;
mod error;
mod keys;
mod messages;

pub use codec::{DecodeError, MAX_REQUEST_BYTES, decode, decode_request, encode};
pub use codes::{Autoreset, Camera, Crash, ErrorCode};
pub use discovery::ServerInfo;
pub use error::{ErrorReply, MAX_ERROR_MESSAGE_BYTES, truncate};
pub use keys::{Operation, client_token_key, clients_key, operation_key, server_token_key, valid_server_id};
pub use messages::{
    BatchReply, CloseReply, CloseRequest, Hello, HelloReply, MakeReply, MakeRequest, RenderReply, RenderRequest,
    ResetRequest, SpaceSpec, StepRequest,
};

/// The protocol version. Every request carries it first; the server refuses other versions.
/// Version 2 added `BatchReply::command`; version 3 made handles 128 random bits and added the
/// `busy` error; version 4 added `HelloReply::build_id` and the `render` operation; version 5
/// added `BatchReply::ref_speed`; version 6 added `MakeReply::warmup_steps`; version 7 added
/// `MakeReply::warnings` (at its end).
pub const PROTOCOL_VERSION: u32 = 7;
