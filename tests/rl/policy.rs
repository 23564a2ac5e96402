//! Policy inference, save/load round trips and bad-input handling.

use aero::rl::{ActionSpace, Activation, Policy};
use aero::Error;

fn temp_path(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-rl-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn continuous_policy() -> Policy {
    let mut p = Policy::init(
        5,
        ActionSpace::Continuous(3),
        &[16, 16],
        Activation::Swish,
        9,
    )
    .unwrap();
    // A head with real magnitude so clamping is exercised.
    for (k, w) in p.actor.layers[2].weight.iter_mut().enumerate() {
        *w = ((k * 13 % 7) as f32 - 3.0) * 0.8;
    }
    p.normaliser.mean = vec![0.5, -1.0, 0.0, 2.0, 0.1];
    p.normaliser.var = vec![4.0, 1.0, 0.25, 9.0, 0.0];
    p.normaliser.count = 123.0;
    p.log_std = vec![-0.5, 0.0, 0.3];
    p.config_json = r#"{"preset":"test"}"#.into();
    p
}

#[test]
fn continuous_action_is_clamped_mean_over_three() {
    let p = continuous_policy();
    let obs = [1.0, 2.0, -3.0, 0.5, 7.0];
    let mut mean = [0.0; 3];
    p.actor_output(&obs, &mut mean).unwrap();
    let mut action = [0.0; 3];
    p.act_deterministic(&obs, &mut action).unwrap();
    for (a, m) in action.iter().zip(&mean) {
        assert_eq!(*a, m.clamp(-3.0, 3.0) / 3.0);
        assert!((-1.0..=1.0).contains(a));
    }
    assert!(
        mean.iter().any(|m| m.abs() > 3.0),
        "test should exercise clamping: {mean:?}"
    );
}

#[test]
fn discrete_action_is_argmax_per_branch() {
    let mut p = Policy::init(
        2,
        ActionSpace::Discrete(vec![3, 2]),
        &[4],
        Activation::Tanh,
        1,
    )
    .unwrap();
    // Head weights zero, biases pick option 2 of branch 0 and option 0 of branch 1.
    p.actor.layers[1].weight.fill(0.0);
    p.actor.layers[1].bias = vec![0.1, -1.0, 0.5, 0.3, 0.2];
    let mut a = [9.0; 2];
    p.act_deterministic(&[0.3, -0.2], &mut a).unwrap();
    assert_eq!(a, [2.0, 0.0]);
}

#[test]
fn save_load_round_trip_is_exact() {
    let p = continuous_policy();
    let path = temp_path("round.safetensors");
    p.save(&path).unwrap();
    let q = Policy::load(&path).unwrap();
    assert_eq!(p, q);
    let d = Policy::init(
        4,
        ActionSpace::Discrete(vec![2, 5]),
        &[8, 8],
        Activation::Tanh,
        3,
    )
    .unwrap();
    d.save(&path).unwrap();
    assert_eq!(Policy::load(&path).unwrap(), d);
}

#[test]
fn bad_inputs_are_errors() {
    let p = continuous_policy();
    let mut a = [0.0; 3];
    assert!(matches!(
        p.act_deterministic(&[0.0; 4], &mut a),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        p.act_deterministic(&[0.0; 5], &mut [0.0; 2]),
        Err(Error::InvalidArgument(_))
    ));
    let nan = [0.0, f32::NAN, 0.0, 0.0, 0.0];
    assert!(matches!(
        p.act_deterministic(&nan, &mut a),
        Err(Error::InvalidArgument(_))
    ));
    let mut broken = p.clone();
    broken.log_std.pop();
    assert!(broken.save(&temp_path("broken.safetensors")).is_err());
}

#[test]
fn corrupt_and_truncated_files_are_format_errors() {
    let p = continuous_policy();
    let path = temp_path("good.safetensors");
    p.save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let bad = temp_path("bad.safetensors");
    for len in [0, 7, 8, 40, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&bad, &bytes[..len]).unwrap();
        let err = Policy::load(&bad).unwrap_err();
        assert!(
            matches!(err, Error::Format { .. }),
            "truncated to {len}: {err}"
        );
    }
    let mut flipped = bytes.clone();
    flipped[3] ^= 0x40; // header length
    std::fs::write(&bad, &flipped).unwrap();
    assert!(matches!(Policy::load(&bad), Err(Error::Format { .. })));
    // Weights with a NaN are rejected on load.
    let text_end = 8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut nan = bytes.clone();
    nan[text_end..text_end + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&bad, &nan).unwrap();
    assert!(Policy::load(&bad).is_err());
    assert!(matches!(
        Policy::load(&temp_path("missing.safetensors")),
        Err(Error::Io { .. })
    ));
}

#[test]
fn a_policy_that_lost_its_checksum_entry_is_refused() {
    let path = temp_path("checksummed.safetensors");
    continuous_policy().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + header_len]).unwrap();
    // Rename the entry in place (same length), then flip a weight's byte.
    let at = header.find("\"checksum\"").expect("a checksum entry");
    let mut damaged = bytes.clone();
    damaged[8 + at + 1..8 + at + 9].copy_from_slice(b"checksun");
    damaged[8 + header_len] ^= 0x01;
    let bad = temp_path("no-checksum.safetensors");
    std::fs::write(&bad, &damaged).unwrap();
    let err = Policy::load(&bad).unwrap_err();
    assert!(
        matches!(err, Error::Format { .. }) && err.to_string().contains("checksum"),
        "{err}"
    );
}
