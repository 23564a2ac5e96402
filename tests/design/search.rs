//! CMA-ES and random search on the real tunnel: budget, best-design tracking, determinism,
//! held-out re-measurement.

use crate::common::design as design_common;

use aero::design::{
    cmaes_search, compare_heldout, design_domain_height, random_search, SearchResult,
};
use design_common::{quick_config, small_car};

fn check(result: &SearchResult, budget: u64) {
    assert!(result.completed);
    assert!(
        result.evaluations <= budget,
        "{} > {budget}",
        result.evaluations
    );
    assert!(result.evaluations + 20 > budget, "budget left unused");
    let best = result.best.as_ref().expect("a best design");
    for p in &result.curve {
        assert!(p.improvement <= best.improvement + 1e-12);
        assert!(p.best_improvement <= best.improvement + 1e-12);
    }
    let steps: Vec<u64> = result.curve.iter().map(|p| p.step).collect();
    assert!(steps.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn random_search_uses_its_budget_and_repeats() {
    let model = small_car(24);
    let config = quick_config();
    let a = random_search(&model, &config, 60, 9, None, &mut |_| true).unwrap();
    check(&a, 60);
    let b = random_search(&model, &config, 60, 9, None, &mut |_| true).unwrap();
    assert_eq!(a.best, b.best);
    // An interrupted run resumed from its partial result ends exactly where the full one does.
    let mut calls = 0;
    let part = random_search(&model, &config, 60, 9, None, &mut |_| {
        calls += 1;
        calls < 2
    })
    .unwrap();
    assert!(!part.completed);
    let resumed = random_search(&model, &config, 60, 9, Some(part), &mut |_| true).unwrap();
    assert_eq!(resumed.best, a.best);
    assert_eq!(resumed.curve, a.curve);
    let c = random_search(&model, &config, 60, 10, None, &mut |_| true).unwrap();
    assert_ne!(a.best, c.best);
}

#[test]
fn cmaes_uses_its_budget_repeats_and_stops_on_request() {
    let model = small_car(24);
    let config = quick_config();
    let a = cmaes_search(&model, &config, 80, 4, None, &mut |_| true).unwrap();
    check(&a, 80);
    let b = cmaes_search(&model, &config, 80, 4, None, &mut |_| true).unwrap();
    assert_eq!(a.best, b.best);
    assert_eq!(a.curve, b.curve);
    let mut calls = 0;
    let stopped = cmaes_search(&model, &config, 80, 4, None, &mut |_| {
        calls += 1;
        calls < 2
    })
    .unwrap();
    assert!(!stopped.completed);
    assert_eq!(stopped.curve.len(), 2);
    // A run whose budget holds no generation is refused, naming the smallest that runs
    // (8 cells: the original and 4 + ⌊3 ln 8⌋ = 10 candidates).
    use aero::design::{run, smallest_budget, Method, RunSpec};
    let mut spec = RunSpec::new(Method::Cmaes, 8, 4, config);
    spec.evaluations = Some(10);
    assert_eq!(smallest_budget(&model, &spec).unwrap(), Some(11));
    let Err(err) = run(&model, &spec, &mut |_| true) else {
        panic!("a run of no generation was accepted");
    };
    assert!(
        err.to_string().contains("smallest that runs is 11"),
        "{err}"
    );
}

#[test]
fn heldout_comparison_is_paired_and_honest() {
    let model = small_car(24);
    let config = quick_config();
    let domain = design_domain_height(&model, &config.env);
    let same = compare_heldout(
        &model,
        &config.tunnel,
        domain,
        &config.heldout,
        model.heights(),
    )
    .unwrap();
    assert_eq!(same.seeds.len(), 3);
    assert_eq!(same.improvement_pct.drag_force, 0.0);
    assert_eq!(same.improvement_stderr_pct.kinetic_energy, 0.0);
    assert!(same.original.stderr.drag_force > 0.0, "seeds must differ");
    // A taller car has more drag on held-out seeds.
    let taller: Vec<f32> = model
        .heights()
        .iter()
        .map(|&h| {
            if h > 0.0 {
                h + 2.0 * model.voxel_size()
            } else {
                0.0
            }
        })
        .collect();
    let cmp = compare_heldout(&model, &config.tunnel, domain, &config.heldout, &taller).unwrap();
    assert!(cmp.improvement_pct.drag_force > 0.0);
    assert!(cmp.improvement_pct.heightmap_sum > 0.0);
}

/// A stopped baseline run checkpoints as one unit (manifest with checksums): a flipped byte in
/// it is refused, and the intact checkpoint resumes to the uninterrupted run's exact result,
/// for random search and CMA-ES (its distribution replayed, not restarted), whichever batch
/// the run stopped after.
#[test]
fn baseline_checkpoint_is_checked_and_resumes() {
    use aero::design::{run, Method, RunSpec};
    let model = small_car(24);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("baseline_checkpoint");
    for method in [Method::Random, Method::Cmaes] {
        let mut spec = RunSpec::new(method, 64, 4, quick_config());
        spec.evaluations = Some(60);
        let whole = run(&model, &spec, &mut |_| true).unwrap();
        for stop_after in [1, 3] {
            let _ = std::fs::remove_dir_all(&dir);
            spec.checkpoint_dir = Some(dir.clone());
            spec.resume = false;
            let mut calls = 0;
            let stopped = run(&model, &spec, &mut |_| {
                calls += 1;
                calls < stop_after
            });
            assert!(matches!(stopped, Err(aero::Error::Cancelled(_))));
            assert!(aero::design::manifest::exists(&dir));
            spec.resume = true;
            if method == Method::Random && stop_after == 1 {
                let part = std::fs::read_dir(&dir)
                    .unwrap()
                    .map(|e| e.unwrap().path())
                    .find(|p| {
                        p.file_name()
                            .unwrap()
                            .to_string_lossy()
                            .starts_with("search-")
                    })
                    .expect("a search part beside the manifest");
                let intact = std::fs::read(&part).unwrap();
                let mut flipped = intact.clone();
                flipped[intact.len() / 2] ^= 0x20;
                std::fs::write(&part, &flipped).unwrap();
                let Err(refused) = run(&model, &spec, &mut |_| true) else {
                    panic!("a corrupted checkpoint was accepted");
                };
                assert!(refused.to_string().contains("damaged"), "{refused}");
                std::fs::write(&part, &intact).unwrap();
            }
            let resumed = run(&model, &spec, &mut |_| true).unwrap();
            let at = format!("{method:?} stopped after {stop_after} batches");
            assert_eq!(resumed.best, whole.best, "{at}");
            assert_eq!(resumed.curve, whole.curve, "{at}");
            assert_eq!(
                resumed.report.tunnel_evaluations, whole.report.tunnel_evaluations,
                "{at}"
            );
        }
    }
}
