//! The wire's machine-readable description, `client_py/quadzen/protocol.json`: every
//! message's fields in wire order with their types (traced from the serde definitions by
//! serde-reflection, so it cannot disagree with them), every code enum, the operations, the
//! key layout and the limits. The Python client builds its decoders from this file and
//! checks its own declarations against it; this test fails when the Rust side no longer
//! produces the committed file.

mod common;

use quadzen_protocol::*;
use serde_json::{Value, json};
use serde_reflection::{Tracer, TracerConfig};

/// The schema as the Rust side describes it now.
fn schema() -> Value {
    let mut tracer = Tracer::new(TracerConfig::default());
    macro_rules! trace {
        ($($t:ty),* $(,)?) => {
            $( tracer.trace_simple_type::<$t>().expect(stringify!($t)); )*
        };
    }
    trace!(
        Hello,
        HelloReply,
        MakeRequest,
        MakeReply,
        ResetRequest,
        StepRequest,
        BatchReply<'static>,
        RenderRequest,
        RenderReply<'static>,
        CloseRequest,
        CloseReply,
        ErrorReply,
    );
    let messages = tracer.registry().expect("every traced type is complete");
    macro_rules! codes {
        ($t:ty) => {
            <$t>::ALL.iter().map(|c| json!({ "name": c.name(), "value": c.code() })).collect::<Vec<_>>()
        };
    }
    json!({
        "protocol_version": PROTOCOL_VERSION,
        "max_request_bytes": MAX_REQUEST_BYTES,
        "max_error_message_bytes": MAX_ERROR_MESSAGE_BYTES,
        "operations": Operation::ALL.iter().map(|op| op.name()).collect::<Vec<_>>(),
        "keys": {
            "operation": operation_key("{server_id}", Operation::Hello).replace("hello", "{operation}"),
            "server_token": server_token_key("{server_id}"),
            "client_token": client_token_key("{server_id}", "{client_id}"),
        },
        "codes": {
            "Autoreset": codes!(Autoreset),
            "Camera": codes!(Camera),
            "Crash": codes!(Crash),
            "ErrorCode": codes!(ErrorCode),
        },
        "messages": messages,
    })
}

#[test]
fn the_committed_schema_is_what_the_rust_side_describes() {
    let text = serde_json::to_string_pretty(&schema()).expect("json") + "\n";
    common::check_committed("client_py/quadzen/protocol.json", text.as_bytes());
}
