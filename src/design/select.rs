//! Choosing the design a run reports among its best candidates. Under particle noise the
//! single best training measurement is biased upward (the winner's curse: of many designs,
//! the luckiest draw wins), so the candidates are measured again on common seeds that no
//! optimiser saw, and the best mean wins. The lattice is deterministic: its ranking stands.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::config::DesignConfig;
use super::env::BestDesign;
use super::measure::{design_domain_height, mix64, training_seed, Probe};
use super::objective::Ratios;
use crate::model::VoxelModel;
use crate::tunnel::{Metrics, Solver};
use crate::Result;

/// How the reported design was chosen (`report.json` key `selection`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Distinct candidates compared.
    pub candidates: usize,
    /// Common seeds each was measured on (0: ranked as measured, the lattice).
    pub seeds: usize,
    /// Rank of the chosen design among the candidates by its training measurement (0 = the
    /// best training measurement won).
    pub chosen_rank: usize,
    /// Mean `Φ − Φ₀` of the chosen design on the selection seeds (its training value for the
    /// lattice).
    pub chosen_improvement: f64,
}

/// Selection seed `index` of a run seeded with `seed` (training domain, its own salt).
fn selection_seed(seed: u64, index: u64) -> u64 {
    training_seed(mix64(seed ^ 0x5E1E_C7ED), index)
}

/// The best of `candidates` (best training measurement first) by `config.selection`, or
/// `None` when there are none.
pub fn select(
    model: &VoxelModel,
    config: &DesignConfig,
    seed: u64,
    candidates: &[BestDesign],
) -> Result<Option<(BestDesign, Selection)>> {
    let n = candidates.len().min(config.selection.candidates);
    if n == 0 {
        return Ok(None);
    }
    let candidates = &candidates[..n];
    if n == 1 || config.tunnel.solver == Solver::Lattice {
        let chosen = candidates[0].clone();
        let record = Selection {
            candidates: n,
            seeds: 0,
            chosen_rank: 0,
            chosen_improvement: chosen.improvement,
        };
        return Ok(Some((chosen, record)));
    }
    let domain = design_domain_height(model, &config.env);
    let template = Probe::new(model, &config.tunnel, domain)?;
    let seeds: Vec<u64> = (0..config.selection.seeds as u64)
        .map(|i| selection_seed(seed, i))
        .collect();
    let measure = |heights: &[f32]| -> Result<Vec<Metrics>> {
        let mut probe = template.share();
        seeds.iter().map(|&s| probe.measure(heights, s)).collect()
    };
    let original = measure(model.heights())?;
    let scores = candidates
        .par_iter()
        .map(|c| {
            let per_seed = measure(&c.heights)?;
            let total: f64 = per_seed
                .iter()
                .zip(&original)
                .map(|(d, o)| {
                    let r = Ratios::of(d, o);
                    config.objective.design_improvement(&r, &c.heights, model)
                })
                .sum();
            Ok(total / seeds.len() as f64)
        })
        .collect::<Result<Vec<f64>>>()?;
    // The first of equal scores: ties go to the better training measurement.
    let (rank, score) =
        scores
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |(k, best), (i, &v)| {
                if v > best {
                    (i, v)
                } else {
                    (k, best)
                }
            });
    let record = Selection {
        candidates: n,
        seeds: seeds.len(),
        chosen_rank: rank,
        chosen_improvement: score,
    };
    Ok(Some((candidates[rank].clone(), record)))
}
