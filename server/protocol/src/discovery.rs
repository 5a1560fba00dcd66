//! What a server says of itself to a discovery query on its token key
//! (`quadzen/v1/servers/<id>`): JSON, not bincode, so that clients of any protocol version can
//! list every server, including those they cannot use.

use serde::{Deserialize, Serialize};

/// One server's identity and capacity.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ServerInfo {
    /// The server's `--id`.
    pub id: String,
    /// The host name of its machine.
    pub host: String,
    /// Threads that step envs.
    pub threads: u32,
    /// Envs it holds at most, over all handles.
    pub env_limit: u64,
    /// Envs alive now.
    pub envs_in_use: u64,
    /// Handles alive now.
    pub handles: u64,
    /// Its protocol version: a client of another one can list it, not use it.
    pub protocol_version: u32,
    /// Its software version.
    pub server_version: String,
    /// Its build (see `HelloReply::build_id`).
    pub build_id: String,
}
