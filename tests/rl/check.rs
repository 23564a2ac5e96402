//! `aero rl-check`: a short CartPole run through the command line, its JSON report, the saved
//! policy, and usage errors.

use std::process::Command;

fn aero() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aero"))
}

#[test]
fn short_cartpole_run_reports_json_and_saves_a_policy() {
    let dir = std::env::temp_dir().join(format!("aero-rl-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let policy = dir.join("cartpole.safetensors");
    let out = aero()
        .args([
            "rl-check", "--env", "cartpole", "--steps", "20000", "--seed", "3", "--envs", "4",
        ])
        .arg("--save-policy")
        .arg(&policy)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["env"], "cartpole");
    let steps = report["steps"].as_u64().unwrap();
    assert!((20_000..20_000 + 256).contains(&steps), "{steps}");
    let ret = report["mean_return_last_100"].as_f64().unwrap();
    assert!(ret > 30.0 && ret <= 500.0, "{ret}");
    assert!(report["episodes"].as_u64().unwrap() > 20);
    assert!(report["steps_per_second"].as_f64().unwrap() > 0.0);
    assert!(report["seconds"].as_f64().unwrap() > 0.0);
    let p = aero::rl::Policy::load(&policy).unwrap();
    assert_eq!(p.observation_size, 4);
    assert_eq!(p.action_space, aero::rl::ActionSpace::Discrete(vec![2]));
    assert!(p.config_json.contains("\"num_epoch\":20"));

    // Same seed → same report (apart from timing).
    let again = aero()
        .args([
            "rl-check", "--env", "cartpole", "--steps", "20000", "--seed", "3", "--envs", "4",
            "--json",
        ])
        .output()
        .unwrap();
    let second: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(
        second["mean_return_last_100"],
        report["mean_return_last_100"]
    );
    assert_eq!(second["episodes"], report["episodes"]);
}

#[test]
fn curve_has_one_line_per_update() {
    let dir = std::env::temp_dir().join(format!("aero-rl-curve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let curve = dir.join("curve.jsonl");
    let out = aero()
        .args([
            "rl-check", "--env", "cartpole", "--steps", "1024", "--seed", "2", "--json",
        ])
        .arg("--curve")
        .arg(&curve)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let text = std::fs::read_to_string(&curve).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // The cartpole preset collects 256 steps per update.
    assert_eq!(lines.len(), 4);
    for (k, u) in lines.iter().enumerate() {
        assert_eq!(u["update"].as_u64(), Some(k as u64 + 1));
        assert_eq!(u["env_steps"].as_u64(), Some(256 * (k as u64 + 1)));
        assert!(u["learning_rate"].as_f64().unwrap() > 0.0);
        assert!(u["entropy"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(lines[3]["episodes"], report["episodes"]);
    let unwritable = aero()
        .args(["rl-check", "--env", "cartpole", "--steps", "256", "--curve"])
        .arg(dir.join("missing").join("curve.jsonl"))
        .output()
        .unwrap();
    assert!(!unwritable.status.success());
    assert!(String::from_utf8_lossy(&unwritable.stderr).contains("curve.jsonl"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn usage_errors_exit_with_code_two() {
    for args in [
        vec!["rl-check", "--env", "cartpole", "--steps", "0"],
        vec![
            "rl-check", "--env", "cartpole", "--steps", "100", "--preset", "nope",
        ],
        vec![
            "rl-check", "--env", "cartpole", "--steps", "100", "--envs", "0",
        ],
        vec!["rl-check", "--env", "mountaincar", "--steps", "100"],
    ] {
        let out = aero().args(&args).output().unwrap();
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
