//! One sample of every message in `tests/vectors/`, as `<name>.bin` (the encoding) and
//! `<name>.json` (the field values). The Python client's tests decode the `.bin` files and
//! compare field by field with the `.json`, and encode requests and compare bytes; this test
//! fails when the Rust encoding no longer matches the committed files. So neither side of the
//! wire can drift unnoticed. JSON writes non-finite floats as null.

mod common;

use std::borrow::Cow;

use quadzen_protocol::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

fn write<T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug>(name: &str, msg: &T) {
    let bytes = encode(msg);
    let back: T = decode(&bytes).expect("round trip");
    assert_eq!(&back, msg, "{name} round-trips");
    common::check_committed(&format!("tests/vectors/{name}.bin"), &bytes);
    let json = serde_json::to_string_pretty(msg).expect("json") + "\n";
    common::check_committed(&format!("tests/vectors/{name}.json"), json.as_bytes());
}

/// A handle whose 16 bytes all differ, so a byte-order slip cannot pass.
const HANDLE: u128 = 0x0f1e_2d3c_4b5a_6978_8796_a5b4_c3d2_e1f0;

fn space(names: &[&str], low: f32, high: f32) -> SpaceSpec {
    SpaceSpec {
        shape: vec![names.len() as u32],
        dtype: "float32".into(),
        low: vec![low; names.len()],
        high: vec![high; names.len()],
        names: names.iter().map(|s| s.to_string()).collect(),
    }
}

#[test]
fn golden_vectors_of_every_message() {
    write("hello", &Hello { version: PROTOCOL_VERSION });
    write(
        "hello_reply",
        &HelloReply {
            protocol_version: PROTOCOL_VERSION,
            server_version: "0.1.0".into(),
            build_id: "0123456789abcdef".into(),
            capabilities: vec!["autoreset:next_step".into(), "autoreset:same_step".into()],
            scenarios: vec!["circle".into(), "lemniscate".into()],
            live_handles: 2,
            live_envs: 65,
        },
    );
    write(
        "make_request",
        &MakeRequest {
            version: PROTOCOL_VERSION,
            client_id: "client-42".into(),
            scenario: "circle".into(),
            inline: 0,
            overrides_json: r#"{"plant":{"latency":0.02}}"#.into(),
            num_envs: 3,
            seed: 12345678901234,
            autoreset: Autoreset::SameStep.code(),
            viewer: "save=flight.rrd".into(),
            view_envs: vec![0, 2],
            view_run: "drag-aware".into(),
            recording_id: "compare-0001".into(),
        },
    );
    write(
        "make_reply",
        &MakeReply {
            handle: HANDLE,
            num_envs: 3,
            observation: space(&["pos_err_x", "pos_err_y"], f32::NEG_INFINITY, f32::INFINITY),
            action: space(&["d_c_cmd", "d_w_x", "d_w_y", "d_w_z"], -1.0, 1.0),
            privileged_names: vec!["mass".into(), "drag_x".into()],
            control_dt: 1.0 / 55.0,
            max_episode_steps: 1100,
            warmup_steps: 55,
            scenario_name: "circle".into(),
            action_mode: "residual".into(),
            autoreset: Autoreset::NextStep.code(),
            viewer_status: String::new(),
            warnings: vec![
                "`controller.mass` = 0.2: the controller believes 0.2 kg for a vehicle of 0.61 kg".into(),
                "`trajectory.speed` = 12: the rotors saturate".into(),
            ],
        },
    );
    write(
        "reset_request",
        &ResetRequest { version: PROTOCOL_VERSION, handle: HANDLE, seeds: vec![1, 2, 3], mask: vec![1, 0, 1] },
    );
    write(
        "step_request",
        &StepRequest {
            version: PROTOCOL_VERSION,
            handle: HANDLE,
            actions: vec![0.5, -0.25, 0.0, 1.0, -1.0, 0.125, 0.75, -0.5],
        },
    );
    write(
        "batch_reply",
        &BatchReply {
            num_envs: 2,
            obs_len: 3,
            obs: Cow::Owned(vec![0.1, -0.2, 0.3, 1.5, 2.5, -3.5]),
            reward: Cow::Owned(vec![-0.5, -1.25]),
            terminated: Cow::Owned(vec![0, 1]),
            truncated: Cow::Owned(vec![1, 0]),
            t: Cow::Owned(vec![0.018, 0.036]),
            e_p: Cow::Owned(vec![0.01, 0.02]),
            ref_speed: Cow::Owned(vec![4.0, 3.5]),
            crash: Cow::Owned(vec![Crash::None.code(), Crash::PositionError.code()]),
            privileged: Cow::Owned(vec![0.61, 0.468, 0.61, 0.5]),
            command: Cow::Owned(vec![9.81, 0.25, -0.5, 0.125, 0.0, 0.0, 0.0, 0.0]),
            final_obs: Cow::Owned(vec![0.0, 0.0, 0.0, 9.0, 8.0, 7.0]),
            final_mask: Cow::Owned(vec![0, 1]),
            reset_mask: Cow::Owned(vec![0, 1]),
        },
    );
    write(
        "render_request",
        &RenderRequest {
            version: PROTOCOL_VERSION,
            handle: HANDLE,
            env: 2,
            width: 480,
            height: 360,
            camera: Camera::Fixed.code(),
        },
    );
    // A 3 x 2 frame whose bytes all differ, so a row/column or channel slip cannot pass.
    let pixels: Vec<u8> = (0..18).map(|i| i * 13 + 1).collect();
    let frame = RenderReply { width: 3, height: 2, rgb: Cow::Owned(pixels.clone()) };
    write("render_reply", &frame);
    let by_ref = RenderReply { rgb: Cow::Borrowed(&pixels), ..frame.clone() };
    assert_eq!(encode(&by_ref), encode(&frame), "the borrowed frame encodes to the same bytes");
    write("close_request", &CloseRequest { version: PROTOCOL_VERSION, handle: HANDLE });
    write("close_reply", &CloseReply { closed: 1 });
    write(
        "error_reply",
        &ErrorReply::new(ErrorCode::BadAction, "actions: env 1, element 2 is NaN; actions must be finite"),
    );
}
