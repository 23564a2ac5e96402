//! Multi-fidelity search: CMA-ES in the fast particle tunnel, its best candidates re-ranked
//! in the lattice tunnel, the winner refined there by a short CMA-ES. The particle tunnel
//! explores cheaply; the lattice, which sees the wake, has the last word.

use std::time::Instant;

use rayon::prelude::*;

use super::baseline::{candidates_of, run_search};
use super::finish::finish;
use super::{Method, Progress, RunOutcome, RunSpec};
use crate::design::config::DesignConfig;
use crate::design::env::BestDesign;
use crate::design::lattice_check::lattice_def;
use crate::design::measure::{design_domain_height, Probe};
use crate::design::objective::Ratios;
use crate::design::search::{keep_top, SearchResult, CMAES_SIGMA, TOP_KEPT};
use crate::model::VoxelModel;
use crate::tunnel::Solver;
use crate::{Error, Result};

/// The particle search, the lattice re-ranking and the refinement, checkpointed in
/// `checkpoint/particle` and `checkpoint/lattice`; the report is the lattice's (training
/// grid and finer grid). `observer` sees both searches' curve points, with evaluations
/// counted over the whole run.
pub(super) fn run_multifidelity_design(
    model: &VoxelModel,
    spec: &RunSpec,
    observer: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RunOutcome> {
    spec.config.validate()?;
    if spec.config.tunnel.solver == Solver::Lattice {
        return Err(Error::invalid(
            "multifidelity searches in a particle tunnel first: set the tunnel solver to free \
             or collisional (the lattice stage uses its lattice settings)",
        ));
    }
    let started = Instant::now();
    let stage = |name: &str| spec.checkpoint_dir.as_ref().map(|d| d.join(name));
    let particle_spec = RunSpec {
        method: Method::Cmaes,
        checkpoint_dir: stage("particle"),
        ..spec.clone()
    };
    let k = spec.config.selection.candidates;
    let refine = spec.config.multifidelity.refine_evaluations;
    let particle_budget = particle_spec.budget();
    let total = particle_budget + k as u64 + refine;
    let (particle, _) = run_search(model, &particle_spec, None, CMAES_SIGMA, observer)?;

    let lattice_config = DesignConfig {
        tunnel: lattice_def(&spec.config.tunnel),
        ..spec.config.clone()
    };
    let candidates: Vec<BestDesign> = candidates_of(&particle).into_iter().take(k).collect();
    let ranked = rank_in_lattice(model, &lattice_config, &candidates)?;
    let mut lattice_evaluations = 1 + candidates.len() as u64;

    let mut top = ranked.clone();
    let mut curve = particle.curve.clone();
    if refine >= 2 && !ranked.is_empty() {
        let dir = stage("lattice");
        // A run stopped before the refinement's first checkpoint starts the refinement afresh.
        let saved = dir
            .as_ref()
            .is_some_and(|d| crate::design::manifest::exists(d));
        let refine_spec = RunSpec {
            method: Method::Cmaes,
            config: lattice_config.clone(),
            checkpoint_dir: dir,
            evaluations: Some(refine),
            resume: spec.resume && saved,
            ..spec.clone()
        };
        let fresh = SearchResult {
            best: Some(ranked[0].clone()),
            top: ranked.clone(),
            curve: Vec::new(),
            evaluations: 0,
            completed: true,
        };
        let offset = particle_budget + k as u64;
        let mut shifted = |p: &Progress| {
            let mut point = p.point;
            point.step += offset;
            observer(&Progress {
                done: p.done + offset,
                total,
                point,
                best: p.best,
            })
        };
        let sigma = spec.config.multifidelity.refine_sigma;
        let (refined, _) = run_search(model, &refine_spec, Some(fresh), sigma, &mut shifted)?;
        lattice_evaluations += refined.evaluations;
        for d in candidates_of(&refined) {
            keep_top(&mut top, &d, TOP_KEPT);
        }
        curve.extend(refined.curve.iter().map(|p| {
            let mut p = *p;
            p.step += offset;
            p
        }));
    }
    let lattice_spec = RunSpec {
        config: lattice_config,
        lattice_check: false,
        ..spec.clone()
    };
    finish(
        model,
        &lattice_spec,
        &top,
        curve,
        particle.evaluations,
        particle.evaluations + lattice_evaluations,
        started.elapsed().as_secs_f64(),
        true,
    )
}

/// `candidates` re-measured in the lattice tunnel (warm from the original's flow), scored by
/// the objective against the lattice original, best first, with the original among them.
fn rank_in_lattice(
    model: &VoxelModel,
    config: &DesignConfig,
    candidates: &[BestDesign],
) -> Result<Vec<BestDesign>> {
    let domain = design_domain_height(model, &config.env);
    let template = Probe::new(model, &config.tunnel, domain)?;
    let original = template.share().measure(model.heights(), 0)?;
    let scored = candidates
        .par_iter()
        .map(|c| {
            let metrics = template.share().measure(&c.heights, 0)?;
            let ratios = Ratios::of(&metrics, &original);
            Ok(BestDesign {
                improvement: config
                    .objective
                    .design_improvement(&ratios, &c.heights, model),
                ratios,
                seed: 0,
                ..c.clone()
            })
        })
        .collect::<Result<Vec<_>>>()?;
    // The original competes too: when every particle candidate is worse in the lattice, the
    // refinement starts from the original instead.
    let cells = candidates.first().map_or(0, |c| c.offsets.len());
    let mut ranked = vec![BestDesign {
        improvement: 0.0,
        offsets: vec![0.0; cells],
        heights: model.heights().to_vec(),
        ratios: Ratios::ONE,
        seed: 0,
    }];
    for d in &scored {
        keep_top(&mut ranked, d, TOP_KEPT);
    }
    Ok(ranked)
}
