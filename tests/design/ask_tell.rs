//! The ask/tell face of the searches: a host that measures each asked design in a tunnel of its
//! own gets the built-in loops' result bit for bit; checkpoints resume exactly; misuse is an
//! error, not a wrong answer.

use crate::common::design as design_common;

use aero::design::{cmaes_search, random_search, Method, Search, SearchResult};
use aero::model::VoxelModel;
use aero::tunnel::{Metrics, Tunnel};
use aero::Error;
use design_common::{quick_config, small_car};

/// Measures one asked batch as an outside host would: a fresh tunnel per design, in order.
fn measure(search: &Search) -> Vec<Metrics> {
    let mut search = search.clone();
    let batch = search.ask().unwrap().expect("a batch").clone();
    let def = search.tunnel_def(&batch);
    batch
        .designs
        .iter()
        .map(|heights| {
            let mut tunnel =
                Tunnel::with_domain_height(search.model(), &def, search.domain_height()).unwrap();
            tunnel.set_heights(heights).unwrap();
            *tunnel.run().unwrap()
        })
        .collect()
}

/// Runs `search` to its end (or `batches` batches) with [`measure`].
fn host_loop(search: &mut Search, batches: usize) {
    for _ in 0..batches {
        if search.ask().unwrap().is_none() {
            return;
        }
        let metrics = measure(search);
        search.tell(&metrics).unwrap();
    }
}

fn run_host(model: &VoxelModel, method: Method, budget: u64, seed: u64) -> SearchResult {
    let mut search = Search::new(model, &quick_config(), method, budget, seed).unwrap();
    host_loop(&mut search, usize::MAX);
    search.into_result()
}

#[test]
fn host_measuring_in_order_matches_the_built_in_cmaes_loop() {
    let model = small_car(24);
    // 600 evaluations: the run stalls and restarts with twice the population (IPOP) on the way.
    let built_in = cmaes_search(&model, &quick_config(), 600, 4, None, &mut |_| true).unwrap();
    let host = run_host(&model, Method::Cmaes, 600, 4);
    assert_eq!(host, built_in);
    let steps: Vec<u64> = built_in.curve.iter().map(|p| p.step).collect();
    let sizes: Vec<u64> = steps.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(
        sizes.iter().any(|&s| s > sizes[0]),
        "no restart with a larger population happened: {sizes:?}"
    );
}

#[test]
fn host_measuring_in_order_matches_the_built_in_random_search() {
    let model = small_car(24);
    let built_in = random_search(&model, &quick_config(), 70, 9, None, &mut |_| true).unwrap();
    let host = run_host(&model, Method::Random, 70, 9);
    assert_eq!(host, built_in);
    assert_eq!(host.evaluations, 70);
}

#[test]
fn a_restored_checkpoint_continues_exactly() {
    let model = small_car(24);
    let config = quick_config();
    for method in [Method::Cmaes, Method::Random] {
        let mut whole = Search::new(&model, &config, method, 150, 11).unwrap();
        host_loop(&mut whole, usize::MAX);
        let mut first = Search::new(&model, &config, method, 150, 11).unwrap();
        host_loop(&mut first, 3);
        assert_eq!(first.batches(), 3);
        let bytes = first.checkpoint().unwrap();
        let mut resumed = Search::restore(&model, &config, method, 150, 11, &bytes).unwrap();
        assert_eq!(resumed.result(), first.result());
        assert_eq!(resumed.ask().unwrap(), first.ask().unwrap());
        host_loop(&mut resumed, usize::MAX);
        assert_eq!(resumed.result(), whole.result(), "{method:?}");
    }
}

#[test]
fn a_checkpoint_of_another_search_or_a_damaged_one_is_refused() {
    let model = small_car(24);
    let config = quick_config();
    let mut search = Search::new(&model, &config, Method::Cmaes, 100, 1).unwrap();
    host_loop(&mut search, 1);
    let bytes = search.checkpoint().unwrap();
    let other_seed = Search::restore(&model, &config, Method::Cmaes, 100, 2, &bytes);
    assert!(
        matches!(other_seed, Err(Error::InvalidArgument(m)) if m.message.contains("another search"))
    );
    let other_car = Search::restore(&small_car(32), &config, Method::Cmaes, 100, 1, &bytes);
    assert!(other_car.is_err());
    let mut damaged = bytes.clone();
    let k = damaged.len() / 2;
    damaged[k] ^= 1;
    let err = Search::restore(&model, &config, Method::Cmaes, 100, 1, &damaged).unwrap_err();
    assert!(matches!(&err, Error::Format { message, .. } if message.contains("checksum")));
    let truncated = &bytes[..bytes.len() - 9];
    assert!(Search::restore(&model, &config, Method::Cmaes, 100, 1, truncated).is_err());
    assert!(Search::restore(&model, &config, Method::Cmaes, 100, 1, b"junk").is_err());
}

#[test]
fn a_checkpoint_file_round_trips() {
    let model = small_car(24);
    let config = quick_config();
    let dir = std::env::temp_dir().join(format!("aero-ask-tell-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("search.ckpt");
    let mut search = Search::new(&model, &config, Method::Random, 60, 3).unwrap();
    host_loop(&mut search, 2);
    search.save(&path).unwrap();
    let loaded = Search::load(&model, &config, Method::Random, 60, 3, &path).unwrap();
    assert_eq!(loaded.result(), search.result());
    let missing = Search::load(&model, &config, Method::Random, 60, 3, &dir.join("no"));
    assert!(matches!(missing, Err(Error::Io { .. })));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn telling_out_of_turn_or_the_wrong_count_is_an_error_and_changes_nothing() {
    let model = small_car(24);
    let mut search = Search::new(&model, &quick_config(), Method::Cmaes, 40, 5).unwrap();
    let err = search.tell(&[]).unwrap_err();
    assert!(err.to_string().contains("ask for one first"), "{err}");
    let asked = search.ask().unwrap().unwrap().clone();
    assert_eq!(
        search.ask().unwrap().unwrap(),
        &asked,
        "asking twice gives the same batch"
    );
    assert!(asked.original, "the first batch measures the original");
    assert_eq!(asked.designs[0], model.heights());
    let metrics = measure(&search);
    let err = search.tell(&metrics[1..]).unwrap_err();
    assert!(err.to_string().contains("got"), "{err}");
    let mut bad = metrics.clone();
    bad[1].drag_force = f64::NAN;
    assert!(matches!(search.tell(&bad), Err(Error::Numerical(_))));
    assert_eq!(search.batches(), 0);
    search.tell(&metrics).unwrap();
    host_loop(&mut search, usize::MAX);
    assert!(search.is_done().unwrap());
    assert!(search.result().evaluations <= 40);
    let err = search.tell(&metrics).unwrap_err();
    assert!(err.to_string().contains("finished"), "{err}");
}

#[test]
fn only_search_methods_have_an_ask_tell_search() {
    let model = small_car(16);
    let config = quick_config();
    for method in [Method::Ppo, Method::MultiFidelity] {
        let err = Search::new(&model, &config, method, 40, 1).unwrap_err();
        assert!(err.to_string().contains("not an ask/tell search"), "{err}");
    }
    assert_eq!(Method::from_name("CMA-ES").unwrap(), Method::Cmaes);
    assert!(Method::from_name("sgd").is_err());
}

#[test]
fn a_tunnel_sized_after_creation_measures_as_one_sized_at_creation() {
    // C and Python hosts make a tunnel, then reserve the batch's domain height
    // (aero_tunnel_new, aero_tunnel_reserve_height); the built-in loop does both at once.
    let model = small_car(24);
    let mut search = Search::new(&model, &quick_config(), Method::Cmaes, 40, 2).unwrap();
    let batch = search.ask().unwrap().unwrap().clone();
    let def = search.tunnel_def(&batch);
    for heights in &batch.designs[..3] {
        let mut at_once = Tunnel::with_domain_height(&model, &def, search.domain_height()).unwrap();
        let mut after = Tunnel::new(&model, &def).unwrap();
        after.reserve_height(search.domain_height()).unwrap();
        at_once.set_heights(heights).unwrap();
        after.set_heights(heights).unwrap();
        assert_eq!(at_once.run().unwrap(), after.run().unwrap());
    }
}
