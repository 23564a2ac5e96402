//! `aero improve`: a trained flow-reading policy proposes designs for one car, the lattice
//! verifies each, and the best verified design is re-measured from rest and reported as
//! `aero train` reports its designs.
//!
//! The policy is applied as `aero train --general` trains it (`general::run_episode`): one
//! control cell per column ([`column_grid`]), the edit limits of [`GeneralConfig`], its
//! lattice tunnel in a domain sized by [`design_domain_height`].
//!
//! 1. Reference: the original run from rest, then once more warm from its own flow (with the
//!    window of one car passage when the tunnel's is automatic). Every proposal is scored
//!    against this warm run, so that a proposal that changes nothing scores about nothing.
//! 2. Proposal 1 is the policy's mean action on the original's flow (its zero-shot design).
//! 3. Every later proposal reads the best verified design so far and its flow (offsets and
//!    flow maps, as the policy saw them in training). Right after a new best is found it is
//!    the policy's mean action there; otherwise it is the mean plus Gaussian noise at the
//!    policy's own standard deviation, drawn from a stream of `seed` and the proposal's
//!    number, so `K` evaluations explore around the policy's suggestion and a seed gives the
//!    same designs for any thread count.
//!    A draw that is the best design again on the voxel grid is drawn again from the same
//!    stream (a mean that stays on the best design gives way to a noisy draw), up to 8 times,
//!    and then skipped without a run: a warm re-run of the same shape would only show the
//!    flow settling further, not a better shape.
//! 4. Each proposal is one lattice run warm from the flow of the design before (as in
//!    training), compared with the warm reference; a lower `Φ` than the best so far (drag
//!    only by default) makes it the best. The original's two runs come on top of the `K`.
//! 5. The best design and the original are then re-measured from rest on the training grid
//!    and on a grid [`crate::design::FINER_GRID`] times finer (`aero train`'s lattice
//!    report); those are the reported numbers. When no proposal beat the warm reference, or
//!    the best one has more drag than the original from rest, the improving proposals before
//!    it are re-measured, newest first, up to 3 in all; when none has less drag than the
//!    original from rest, the original is reported (`kept_original`), so the reported design
//!    never has more drag than the car given.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::env::BestDesign;
use super::general::{cell_env, column_grid, GeneralConfig};
use super::lattice_check::{compare_finer_grid, compare_lattice};
use super::measure::{design_domain_height, Comparison};
use super::objective::Ratios;
use super::report::Report;
use super::run::RunOutcome;
use super::search::CurvePoint;
use super::{apply_cell_action, cell_features, FlowMaps, MASK_CHANNEL, MAX_HEIGHTMAP_SUM_CHANGE};
use crate::model::{round_to_voxels, VoxelModel};
use crate::rng::{mix64, Rng};
use crate::tunnel::{Metrics, Tunnel};
use crate::{Error, Result};

mod policy;

pub use policy::{ImprovePolicy, SHIPPED_SOURCE};

/// Proposals of `aero improve` when not given.
pub const DEFAULT_IMPROVE_EVALUATIONS: u64 = 32;

/// Most proposals one call may ask for (each is a lattice run of seconds).
pub const MAX_IMPROVE_EVALUATIONS: u64 = 4096;

/// Lattice runs besides the proposals: the original twice, then the original and the best
/// design from rest on the training grid and on the finer grid.
pub const IMPROVE_EXTRA_RUNS: u64 = 6;

/// Noisy draws of one proposal that may round back to the best design before it is skipped.
const REDRAWS: usize = 8;

/// Improving proposals re-measured from rest, newest first, until one has less drag than the
/// original: a warm run ranks a design with the flow of the one before it, and the best warm
/// design can lose from rest where an earlier one wins.
const FROM_REST_TRIES: usize = 3;

/// What to improve a car with.
#[derive(Debug, Clone, PartialEq)]
pub struct ImproveSpec {
    /// The policy and where it came from.
    pub policy: ImprovePolicy,
    /// Proposals `K` (warm lattice runs), 1..=[`MAX_IMPROVE_EVALUATIONS`].
    pub evaluations: u64,
    /// Seed of the exploration noise.
    pub seed: u64,
    /// Edit limits (`max_cut`, `max_add`, voxels), objective and lattice tunnel; the other
    /// fields play no part. Default [`GeneralConfig::default`], the settings of training.
    pub config: GeneralConfig,
}

impl ImproveSpec {
    /// `K` = [`DEFAULT_IMPROVE_EVALUATIONS`], seed 0 and the training settings.
    pub fn new(policy: ImprovePolicy) -> ImproveSpec {
        ImproveSpec {
            policy,
            evaluations: DEFAULT_IMPROVE_EVALUATIONS,
            seed: 0,
            config: GeneralConfig::default(),
        }
    }

    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_IMPROVE_EVALUATIONS).contains(&self.evaluations) {
            return Err(Error::invalid(format!(
                "evaluations must be 1..={MAX_IMPROVE_EVALUATIONS} (each a lattice run), got {}",
                self.evaluations
            ))
            .with_field("evaluations"));
        }
        ImprovePolicy::new(self.policy.policy.clone(), &self.policy.source)?;
        let solver = self.config.tunnel.solver;
        if solver != crate::tunnel::Solver::Lattice {
            return Err(Error::invalid(format!(
                "improving reads the lattice's flow, so the tunnel's solver must be lattice, not {}",
                solver.name()
            ))
            .with_field("tunnel"));
        }
        self.config.validate()
    }
}

/// How far [`improve`] has come, passed to its observer after every lattice run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImproveProgress {
    /// Lattice runs done and in all (`K` + [`IMPROVE_EXTRA_RUNS`]).
    pub runs_done: u64,
    pub runs_total: u64,
    /// Proposals measured so far, of `K`.
    pub proposals_done: u64,
    /// Drag of the warm reference, N (NaN before it is measured).
    pub reference_drag: f64,
    /// Drag of the best design so far (warm runs), N (NaN before the reference).
    pub best_drag: f64,
}

/// Whether two designs of `model` are the same on the voxel grid the lattice sees.
fn same_design(model: &VoxelModel, a: &[f32], b: &[f32]) -> bool {
    let vs = model.voxel_size();
    a.iter()
        .zip(b)
        .all(|(&x, &y)| round_to_voxels(x, vs) == round_to_voxels(y, vs))
}

/// What [`improve`] found, recorded in `report.json` under `policy`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyImprovement {
    /// Where the policy came from: `shipped` or its file.
    pub source: String,
    /// Proposals `K`.
    pub proposals: u64,
    /// Proposals that beat the best before them.
    pub improvements: u64,
    /// Drag of the original's warm reference run, N.
    pub warm_reference_drag: f64,
    /// Drag of the reported design's warm run, N (the reference's when the original is
    /// reported).
    pub warm_best_drag: f64,
    /// `H_s / H_s₀ − 1` of the reported design (0 for the original).
    pub heightmap_sum_change: f64,
    /// True when the original is reported: no proposal beat it warm, or none of the newest
    /// improving ones re-measured from rest had less drag than it.
    pub kept_original: bool,
}

/// Everything [`improve`] produced: the design run's outcome (report, curve of the
/// proposals, best design, heat maps), ready for [`crate::design::write_report_files`] and
/// [`crate::design::write_design_files`].
pub struct ImproveOutcome {
    pub run: RunOutcome,
    /// The `policy` section of the report.
    pub policy: PolicyImprovement,
}

/// Improves `model` with `spec.policy` as the module documentation describes. `progress`
/// sees every lattice run; setting `cancel` stops within one lattice step with
/// `Err(Cancelled)`.
pub fn improve(
    model: &VoxelModel,
    spec: &ImproveSpec,
    progress: &mut dyn FnMut(&ImproveProgress),
    cancel: &AtomicBool,
) -> Result<ImproveOutcome> {
    let started = Instant::now();
    spec.validate()?;
    let config = &spec.config;
    let policy = &spec.policy.policy;
    let grid = column_grid(model).map_err(|e| e.with_field("car"))?;
    let env = cell_env(&grid, config);
    let (gx, gy, cells) = (grid.grid_x(), grid.grid_y(), grid.cells());
    let domain = design_domain_height(model, &env);
    let k_total = spec.evaluations;
    let mut state = ImproveProgress {
        runs_done: 0,
        runs_total: k_total + IMPROVE_EXTRA_RUNS,
        proposals_done: 0,
        reference_drag: f64::NAN,
        best_drag: f64::NAN,
    };
    let run = |tunnel: &mut Tunnel, state: &mut ImproveProgress| -> Result<Metrics> {
        let metrics = *tunnel.run_with_progress(&mut |_| !cancel.load(Ordering::SeqCst))?;
        state.runs_done += 1;
        Ok(metrics)
    };

    let mut tunnel = Tunnel::with_domain_height(model, &config.tunnel, domain)?;
    run(&mut tunnel, &mut state)?;
    progress(&state);
    if config.tunnel.lattice_window == 0 {
        // Warm runs average whole car passages, as in training.
        let passage = tunnel.lattice_passage_window()?;
        tunnel.set_lattice_window(passage);
    }
    let reference = run(&mut tunnel, &mut state)?;
    state.reference_drag = reference.drag_force;
    state.best_drag = reference.drag_force;
    progress(&state);

    let mut best = BestDesign {
        improvement: 0.0,
        offsets: vec![0.0; cells],
        heights: model.heights().to_vec(),
        ratios: Ratios::ONE,
        seed: 0,
    };
    let mut best_maps = FlowMaps::from_tunnel(&tunnel)?;
    // Every design that beat the best before it: (design, ΔH_s, warm drag in N).
    let mut improving: Vec<(BestDesign, f64, f64)> = Vec::new();
    let (mut improvements, mut fresh_best) = (0u64, true);
    let std = policy.std();
    let mut curve = Vec::with_capacity(k_total as usize);
    for k in 1..=k_total {
        let input = cell_features(&grid, &env, &best.offsets, &best_maps)?;
        let mean = policy.forward(&input, gy, gx)?.mean;
        let mask = &input[MASK_CHANNEL * cells..(MASK_CHANNEL + 1) * cells];
        let noisy = |rng: &mut Rng| -> Vec<f32> {
            mean.iter()
                .zip(mask)
                .map(|(&m, &on)| {
                    if on != 0.0 {
                        m + std * rng.normal() as f32
                    } else {
                        0.0
                    }
                })
                .collect()
        };
        let mut rng = Rng::stream(mix64(spec.seed ^ 0x696D_7072_6F76_6500), k);
        let mut edit = if fresh_best {
            apply_cell_action(model, &grid, &env, &mean, MAX_HEIGHTMAP_SUM_CHANGE)?
        } else {
            apply_cell_action(
                model,
                &grid,
                &env,
                &noisy(&mut rng),
                MAX_HEIGHTMAP_SUM_CHANGE,
            )?
        };
        // A design that rounds to the best one is drawn again (a mean that stays on the best
        // design is replaced by a noisy draw), a few times at most.
        for _ in 0..REDRAWS {
            if !same_design(model, &edit.heights, &best.heights) {
                break;
            }
            edit = apply_cell_action(
                model,
                &grid,
                &env,
                &noisy(&mut rng),
                MAX_HEIGHTMAP_SUM_CHANGE,
            )?;
        }
        if same_design(model, &edit.heights, &best.heights) {
            // The lattice would see the best design again; its warm re-run would only show
            // how far the flow has still settled, not a better shape.
            fresh_best = false;
            state.runs_total -= 1;
            state.proposals_done = k;
            progress(&state);
            continue;
        }
        tunnel.set_heights(&edit.heights)?;
        let metrics = run(&mut tunnel, &mut state)?;
        let ratios = Ratios::of(&metrics, &reference);
        let improvement = config
            .objective
            .design_improvement(&ratios, &edit.heights, model);
        fresh_best = improvement > best.improvement;
        if fresh_best {
            improvements += 1;
            best = BestDesign {
                improvement,
                offsets: edit.offsets,
                heights: edit.heights,
                ratios,
                seed: 0,
            };
            best_maps = FlowMaps::from_tunnel(&tunnel)?;
            improving.push((best.clone(), edit.heightmap_sum_change, metrics.drag_force));
            state.best_drag = metrics.drag_force;
        }
        curve.push(CurvePoint {
            step: 2 + k,
            improvement,
            best_improvement: best.improvement,
            ratios,
            metrics,
        });
        state.proposals_done = k;
        progress(&state);
    }
    drop(tunnel);
    let optimisation_runs = state.runs_done;

    // From rest, as `aero train` reports a lattice design: the newest improving design first,
    // then the ones before it while they lose to the original.
    let mut verified = None;
    let mut last = None;
    for (tried, (design, hs_change, warm_drag)) in
        improving.iter().rev().take(FROM_REST_TRIES).enumerate()
    {
        if tried > 0 {
            state.runs_total += 2;
        }
        let (comparison, heatmaps) =
            compare_lattice(model, &config.tunnel, domain, &design.heights, cancel)?;
        state.runs_done += 2;
        progress(&state);
        if comparison.optimised.mean.drag_force <= comparison.original.mean.drag_force {
            verified = Some((design.clone(), *hs_change, *warm_drag, comparison, heatmaps));
            break;
        }
        last = Some((comparison.original.mean, heatmaps));
    }
    if improving.is_empty() {
        let (comparison, heatmaps) =
            compare_lattice(model, &config.tunnel, domain, model.heights(), cancel)?;
        state.runs_done += 2;
        progress(&state);
        last = Some((comparison.original.mean, heatmaps));
    }
    let kept_original = verified.is_none();
    let (best_hs_change, warm_best_drag, comparison, heatmaps);
    if let Some((design, hs_change, warm_drag, c, maps)) = verified {
        best = design;
        (best_hs_change, warm_best_drag, comparison, heatmaps) = (hs_change, warm_drag, c, maps);
    } else {
        best = BestDesign {
            improvement: 0.0,
            offsets: vec![0.0; cells],
            heights: model.heights().to_vec(),
            ratios: Ratios::ONE,
            seed: 0,
        };
        let (original, [before, _]) = last.expect("the original was measured from rest");
        best_hs_change = 0.0;
        warm_best_drag = reference.drag_force;
        comparison = Comparison::single(original, original);
        heatmaps = [before.clone(), before];
    }
    let finer = compare_finer_grid(model, &config.tunnel, domain, &best.heights, cancel)?;
    state.runs_done += 2;
    progress(&state);

    let mut report = Report::new(
        model.name(),
        &config.objective,
        "policy",
        k_total,
        optimisation_runs,
        started.elapsed().as_secs_f64(),
        spec.seed,
        true,
        best.improvement,
        &comparison,
    );
    report.set_tunnel(&config.tunnel);
    report.set_finer_grid(finer);
    let summary = PolicyImprovement {
        source: spec.policy.source.clone(),
        proposals: k_total,
        improvements,
        warm_reference_drag: reference.drag_force,
        warm_best_drag,
        heightmap_sum_change: best_hs_change,
        kept_original,
    };
    report.policy = Some(summary.clone());
    let [heatmap_before, heatmap_after] = heatmaps;
    Ok(ImproveOutcome {
        run: RunOutcome {
            report,
            curve,
            best,
            comparison,
            heatmap_before,
            heatmap_after,
            policy: None,
        },
        policy: summary,
    })
}
