//! The codec: round trips, the version check, the size limit, and hostile bytes.

use std::borrow::Cow;

use proptest::prelude::*;
use quadzen_protocol::*;

#[test]
fn a_request_of_another_version_is_refused_with_both_versions_named() {
    let bytes = encode(&StepRequest { version: PROTOCOL_VERSION + 1, handle: 1, actions: vec![] });
    let err = decode_request::<StepRequest>(&bytes).expect_err("refused");
    let msg = err.to_string();
    assert!(msg.contains("version mismatch") && msg.contains(&format!("{}", PROTOCOL_VERSION + 1)), "{msg}");
}

#[test]
fn a_forged_length_cannot_force_a_huge_allocation() {
    // version, handle, then a Vec<f32> length of 2^60 with no data behind it.
    let mut bytes = Vec::new();
    bytes.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    bytes.extend_from_slice(&7u128.to_le_bytes());
    bytes.extend_from_slice(&(1u64 << 60).to_le_bytes());
    let err = decode_request::<StepRequest>(&bytes).expect_err("refused");
    assert!(matches!(err, DecodeError::Truncated { len: 28, .. }), "{err}");
    assert!(err.to_string().contains("a length field claims more than was sent"), "{err}");
}

#[test]
fn trailing_bytes_are_an_error() {
    let mut bytes = encode(&CloseRequest { version: PROTOCOL_VERSION, handle: 1 });
    bytes.push(0);
    assert!(matches!(decode_request::<CloseRequest>(&bytes), Err(DecodeError::Trailing { extra: 1, .. })));
}

#[test]
fn too_short_for_a_version() {
    assert!(matches!(decode_request::<Hello>(&[1, 0]), Err(DecodeError::TooShort(2))));
}

#[test]
fn step_request_layout_puts_actions_at_byte_28() {
    let handle = 0x0123_4567_89ab_cdef_fedc_ba98_7654_3210u128;
    let bytes = encode(&StepRequest { version: PROTOCOL_VERSION, handle, actions: vec![1.5, -2.0] });
    assert_eq!(bytes.len(), 4 + 16 + 8 + 2 * 4);
    assert_eq!(&bytes[4..20], &handle.to_le_bytes());
    assert_eq!(&bytes[20..28], &2u64.to_le_bytes());
    assert_eq!(&bytes[28..32], &1.5f32.to_le_bytes());
}

proptest! {
    #[test]
    fn step_requests_round_trip(handle in any::<u128>(), actions in proptest::collection::vec(any::<f32>(), 0..64)) {
        let msg = StepRequest { version: PROTOCOL_VERSION, handle, actions };
        let back: StepRequest = decode_request(&encode(&msg)).expect("round trip");
        prop_assert_eq!(back.handle, msg.handle);
        prop_assert_eq!(back.actions.len(), msg.actions.len());
        for (a, b) in back.actions.iter().zip(&msg.actions) {
            prop_assert_eq!(a.to_bits(), b.to_bits());
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = decode_request::<MakeRequest>(&bytes);
        let _ = decode_request::<StepRequest>(&bytes);
        let _ = decode::<BatchReply>(&bytes);
    }
}

#[test]
fn a_reply_over_borrowed_arrays_decodes_to_the_same_values() {
    let obs = [1.0, 2.0];
    let command = [9.81, 0.25, -0.5, 0.125];
    let borrowed = BatchReply {
        num_envs: 1,
        obs_len: 2,
        obs: Cow::Borrowed(&obs),
        reward: Cow::Borrowed(&[-1.0]),
        terminated: Cow::Borrowed(&[0]),
        truncated: Cow::Borrowed(&[1]),
        command: Cow::Borrowed(&command),
        ..BatchReply::default()
    };
    let back: BatchReply = decode(&encode(&borrowed)).expect("decodes");
    assert!(matches!(back.obs, Cow::Owned(_)), "a decoded reply owns its arrays");
    assert_eq!(back, borrowed);
}

#[test]
fn a_request_over_the_limit_is_refused_before_decoding() {
    let mut bytes = encode(&Hello { version: PROTOCOL_VERSION });
    bytes.resize(MAX_REQUEST_BYTES + 1, 0);
    assert!(matches!(decode_request::<Hello>(&bytes), Err(DecodeError::TooLarge(n)) if n == MAX_REQUEST_BYTES + 1));
}

fn f32s(max: usize) -> impl Strategy<Value = Vec<f32>> {
    proptest::collection::vec(any::<f32>(), 0..max)
}

fn u8s(max: usize) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(any::<u8>(), 0..max)
}

proptest! {
    #[test]
    fn the_bulk_batch_reply_encoder_writes_bincodes_bytes(
        (num_envs, obs_len) in (any::<u32>(), any::<u32>()),
        (obs, reward, t, e_p, ref_speed, privileged, command, final_obs) in
            (f32s(64), f32s(8), f32s(8), f32s(8), f32s(8), f32s(32), f32s(16), f32s(64)),
        (terminated, truncated, crash, final_mask, reset_mask) in (u8s(8), u8s(8), u8s(8), u8s(8), u8s(8)),
    ) {
        let reply = BatchReply {
            num_envs,
            obs_len,
            obs: Cow::Owned(obs),
            reward: Cow::Owned(reward),
            terminated: Cow::Owned(terminated),
            truncated: Cow::Owned(truncated),
            t: Cow::Owned(t),
            e_p: Cow::Owned(e_p),
            ref_speed: Cow::Owned(ref_speed),
            crash: Cow::Owned(crash),
            privileged: Cow::Owned(privileged),
            command: Cow::Owned(command),
            final_obs: Cow::Owned(final_obs),
            final_mask: Cow::Owned(final_mask),
            reset_mask: Cow::Owned(reset_mask),
        };
        prop_assert_eq!(reply.to_bytes(), encode(&reply));
    }
}
