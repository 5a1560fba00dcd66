//! Key expressions: everything lives under `quadzen/v1/<server-id>/`.
//!
//! `v1` versions the key layout, not the messages, and stays while the layout does (it has
//! not changed since protocol 1). Each message carries [`PROTOCOL_VERSION`](crate::PROTOCOL_VERSION)
//! itself, so a client of another protocol version still reaches the server's `hello` and is
//! told of the mismatch by name; were the version in the key, it would hear nothing at all.

/// The operations, one queryable key each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Operation {
    /// Versions and capabilities.
    Hello,
    /// Create a handle of N envs.
    Make,
    /// Reset some or all envs of a handle.
    Reset,
    /// Step all envs of a handle.
    Step,
    /// Free a handle.
    Close,
    /// Draw one env's frame.
    Render,
}

impl Operation {
    /// All operations.
    pub const ALL: [Operation; 6] =
        [Operation::Hello, Operation::Make, Operation::Reset, Operation::Step, Operation::Close, Operation::Render];

    /// The last key segment.
    pub fn name(self) -> &'static str {
        match self {
            Operation::Hello => "hello",
            Operation::Make => "make",
            Operation::Reset => "reset",
            Operation::Step => "step",
            Operation::Close => "close",
            Operation::Render => "render",
        }
    }

    /// The operation named by the last segment of `key`.
    pub fn from_key(key: &str) -> Option<Operation> {
        let last = key.rsplit('/').next()?;
        Operation::ALL.into_iter().find(|op| op.name() == last)
    }
}

/// Liveliness key of one server: `quadzen/v1/servers/<server_id>`. Its presence says the
/// server is up; a second server of the same id refuses to start while it is seen.
pub fn server_token_key(server_id: &str) -> String {
    format!("quadzen/v1/servers/{server_id}")
}

/// Whether `id` can be a server id: 1 to 64 of `[A-Za-z0-9_.-]` (no key-expression syntax),
/// and not `servers`, whose keys would overlap the server tokens.
pub fn valid_server_id(id: &str) -> bool {
    (1..=64).contains(&id.len())
        && id != "servers"
        && id.chars().all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c))
        && !id.chars().all(|c| c == '.')
}

/// `quadzen/v1/<server_id>/<op>`.
pub fn operation_key(server_id: &str, op: Operation) -> String {
    format!("quadzen/v1/{server_id}/{}", op.name())
}

/// Liveliness key of one client: `quadzen/v1/<server_id>/clients/<client_id>`.
pub fn client_token_key(server_id: &str, client_id: &str) -> String {
    format!("quadzen/v1/{server_id}/clients/{client_id}")
}

/// Liveliness key expression of all clients of a server.
pub fn clients_key(server_id: &str) -> String {
    format!("quadzen/v1/{server_id}/clients/*")
}
