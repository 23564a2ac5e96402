//! `aero::design::improve`: a policy's proposals verified in the lattice, deterministic for a
//! seed on any thread count, never reporting more drag than the original, and bad inputs.

use std::sync::atomic::AtomicBool;

use aero::design::general::GeneralConfig;
use aero::design::improve::{improve, ImprovePolicy, ImproveSpec, SHIPPED_SOURCE};
use aero::design::{FLOW_CHANNELS, MASK_CHANNEL};
use aero::model::family::Family;
use aero::model::VoxelModel;
use aero::rl::ConvPolicy;
use aero::Error;

/// A 16-column generated car (held-out seed: a car the policy never trained on).
fn car() -> VoxelModel {
    VoxelModel::generate(9, &Family::all(), 16).unwrap()
}

/// K proposals of the shipped policy in a loose lattice (as the general training tests').
fn spec(evaluations: u64, threads: u32) -> ImproveSpec {
    let mut config = GeneralConfig::default();
    config.tunnel.lattice_tolerance = 0.05;
    config.tunnel.lattice_max_steps = 1500;
    config.tunnel.threads = threads;
    ImproveSpec {
        evaluations,
        seed: 3,
        config,
        ..ImproveSpec::new(ImprovePolicy::shipped().unwrap())
    }
}

fn invalid_field(err: Error) -> Vec<&'static str> {
    match err {
        Error::InvalidArgument(m) => m.fields.clone(),
        other => panic!("expected an invalid argument, got {other}"),
    }
}

#[test]
fn proposals_are_deterministic_across_threads_and_never_worse() {
    let never = AtomicBool::new(false);
    let model = car();
    let mut seen = Vec::new();
    let one = improve(&model, &spec(3, 1), &mut |p| seen.push(*p), &never).unwrap();
    let two = improve(&model, &spec(3, 2), &mut |_| {}, &never).unwrap();
    assert_eq!(one.run.best.heights, two.run.best.heights);
    assert_eq!(one.policy, two.policy);
    let (r1, r2) = (&one.run.report, &two.run.report);
    assert_eq!(r1.optimised, r2.optimised);
    assert_eq!(r1.improvement_pct_finer_grid, r2.improvement_pct_finer_grid);
    assert_eq!(one.run.curve.len(), two.run.curve.len());

    let p = &one.policy;
    assert_eq!(p.source, SHIPPED_SOURCE);
    assert_eq!(p.proposals, 3);
    assert!(p.warm_best_drag <= p.warm_reference_drag, "{p:?}");
    assert!(r1.optimised.drag_force <= r1.original.drag_force, "{r1:?}");
    assert_eq!(r1.method, "policy");
    assert_eq!(r1.solver, "lattice");
    assert!(r1.finer_grid.is_some());
    let json: serde_json::Value = serde_json::from_str(&r1.to_json()).unwrap();
    assert_eq!(json["policy"]["source"], "shipped");
    assert!(r1.to_markdown().contains("Policy: shipped"));
    // Progress after every run: the original twice, the proposals run, four from rest.
    let last = seen.last().unwrap();
    assert_eq!(last.runs_done, last.runs_total);
    assert_eq!(last.proposals_done, 3);
    assert!(last.reference_drag.is_finite());
}

#[test]
fn bad_inputs_are_clear_errors() {
    let never = AtomicBool::new(false);
    let model = car();
    let run = |s: &ImproveSpec, m: &VoxelModel| improve(m, s, &mut |_| {}, &never);
    for k in [0, 1_000_000] {
        let err = run(&spec(k, 0), &model).err().unwrap();
        assert_eq!(invalid_field(err), ["evaluations"]);
    }
    let mut particles = spec(2, 0);
    particles.config.tunnel.solver = aero::tunnel::Solver::Free;
    let err = run(&particles, &model).err().unwrap();
    assert!(err.to_string().contains("lattice"), "{err}");
    assert_eq!(invalid_field(err), ["tunnel"]);
    let frozen = model
        .clone()
        .with_editable(vec![false; model.nx() * model.ny()])
        .unwrap();
    let err = run(&spec(2, 0), &frozen).err().unwrap();
    assert!(err.to_string().contains("no editable column"), "{err}");
    assert_eq!(invalid_field(err), ["car"]);

    // A policy for another feature layout.
    let other = ConvPolicy::init(FLOW_CHANNELS - 1, 4, MASK_CHANNEL, 1).unwrap();
    let err = ImprovePolicy::new(other.clone(), "other.safetensors").unwrap_err();
    assert_eq!(invalid_field(err), ["policy"]);
    let sneaked = ImproveSpec {
        policy: ImprovePolicy {
            policy: other,
            source: "other".into(),
        },
        ..spec(2, 0)
    };
    assert_eq!(
        invalid_field(run(&sneaked, &model).err().unwrap()),
        ["policy"]
    );

    // Missing, damaged and non-safetensors files.
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("improve_bad_policy");
    std::fs::create_dir_all(&dir).unwrap();
    let missing = ImprovePolicy::load(&dir.join("missing.safetensors")).unwrap_err();
    assert!(matches!(missing, Error::Io { .. }), "{missing}");
    let damaged = dir.join("damaged.safetensors");
    std::fs::write(&damaged, b"not a policy").unwrap();
    let err = ImprovePolicy::load(&damaged).unwrap_err();
    assert!(matches!(err, Error::Format { .. }), "{err}");
    let err = ImprovePolicy::load(&dir.join("policy.onnx")).unwrap_err();
    assert_eq!(invalid_field(err), ["policy"]);
}

#[test]
fn cancel_stops_with_cancelled() {
    let stop = AtomicBool::new(true);
    let err = improve(&car(), &spec(2, 0), &mut |_| {}, &stop)
        .err()
        .unwrap();
    assert!(matches!(err, Error::Cancelled(_)), "{err}");
}

#[test]
fn more_proposals_fall_back_to_an_earlier_design_that_holds_from_rest() {
    // A held-out sports car on which the shipped policy's first proposal takes drag off from
    // rest, but with 8 proposals the best warm one does not (measured: −0.5 % at K = 1, and
    // the original was reported at K = 8 before the fallback).
    let never = AtomicBool::new(false);
    let model = VoxelModel::generate(89, &Family::all(), 24).unwrap();
    let run = |k| {
        let spec = ImproveSpec {
            evaluations: k,
            ..ImproveSpec::new(ImprovePolicy::shipped().unwrap())
        };
        improve(&model, &spec, &mut |_| {}, &never).unwrap()
    };
    let (first, more) = (run(1), run(8));
    eprintln!("K = 1: {:?}\nK = 8: {:?}", first.policy, more.policy);
    assert!(
        !first.policy.kept_original,
        "the case needs a gain at K = 1"
    );
    assert!(
        (2..=3).contains(&more.policy.improvements),
        "the case needs 2 or 3 improving proposals at K = 8: {:?}",
        more.policy
    );
    // Proposal 1 is the same design in both runs, so the fallback reaches it.
    assert!(!more.policy.kept_original, "{:?}", more.policy);
    let r = &more.run.report;
    assert!(r.optimised.drag_force < r.original.drag_force, "{r:?}");
}
