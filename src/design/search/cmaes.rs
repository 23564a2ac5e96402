//! CMA-ES as an ask/tell proposer: the `cmaes` crate (default population `4 + ⌊3 ln K⌋`)
//! with IPOP restarts.
//!
//! The crate only runs generations against an objective function it calls itself, so the
//! distribution is rebuilt by replay: the crate is deterministic for a seed, and feeding it
//! the objective values already told reproduces its state exactly. Each generation costs one
//! replay of the generations before it in the current restart (cheap next to a tunnel
//! evaluation), and a checkpoint is just the told metrics.

use cmaes::{CMAESOptions, DVector, Mode, ObjectiveFunction};

use super::ask_tell::{Proposer, Round, Start};
use super::{best_value, mix_restart, unit_from_offsets, Scored, SearchResult, CMAES_STALL};
use crate::{Error, Result};

/// CMA-ES state of the current restart, as the inputs that rebuild it.
#[derive(Debug, Clone)]
struct Restart {
    /// Restart number (seeds the crate's sampler).
    index: u64,
    /// Population size; 0 = the crate's default.
    population: usize,
    /// Initial mean, unit box.
    mean: Vec<f64>,
    /// Objective values told for each generation of this restart, in sample order.
    told: Vec<Vec<f64>>,
    /// Best value when the restart began or last improved.
    best_then: f64,
    /// Generations without a better design.
    stalled: u64,
    /// Candidates of the next generation, when the last replay sampled them.
    next: Option<(usize, Vec<Vec<f64>>)>,
}

/// What a replay of a restart gives.
struct Replayed {
    /// Population size.
    lambda: usize,
    /// True when the crate's stopping tests fired on the last told generation.
    stopped: bool,
    /// The next generation's candidates.
    next: Vec<Vec<f64>>,
}

/// The crate's objective during a replay: the told values in order, then it records the
/// points of the next generation.
struct Tape {
    values: std::vec::IntoIter<f64>,
    sampled: Vec<Vec<f64>>,
}

impl ObjectiveFunction for Tape {
    fn evaluate(&mut self, x: &DVector<f64>) -> f64 {
        match self.values.next() {
            Some(v) => v,
            None => {
                self.sampled.push(x.as_slice().to_vec());
                0.0
            }
        }
    }
}

impl Restart {
    fn new(index: u64, population: usize, mean: Vec<f64>, best_then: f64) -> Restart {
        Restart {
            index,
            population,
            mean,
            told: Vec::new(),
            best_then,
            stalled: 0,
            next: None,
        }
    }

    /// Rebuilds the crate's state from the told generations and samples the next one.
    fn replay(&self, seed: u64, sigma: f64) -> Result<Replayed> {
        let mut options = CMAESOptions::new(self.mean.clone(), sigma).mode(Mode::Maximize);
        if self.population > 0 {
            options = options.population_size(self.population);
        }
        let tape = Tape {
            values: self.told.concat().into_iter(),
            sampled: Vec::new(),
        };
        let mut state = options
            .seed(mix_restart(seed, self.index))
            .tol_stagnation(1_000_000)
            .tol_fun_hist(0.0)
            .build(tape)
            .map_err(|e| Error::invalid(format!("CMA-ES options: {e:?}")))?;
        let lambda = state.parameters().lambda();
        let mut stopped = false;
        for _ in &self.told {
            stopped = state.next().is_some();
        }
        let _ = state.next();
        let next = state.into_objective_function().sampled;
        debug_assert_eq!(next.len(), lambda);
        Ok(Replayed {
            lambda,
            stopped,
            next,
        })
    }
}

/// The CMA-ES proposer: the current restart.
#[derive(Debug, Clone)]
pub(super) struct Cmaes {
    restart: Restart,
    /// Initial step size of every restart, unit box.
    sigma: f64,
}

impl Cmaes {
    /// A fresh CMA-ES from the origin, or for a continued search a restart around its best
    /// design (numbered past the generations already run, so its samples are new).
    pub fn new(start: &Start) -> Cmaes {
        let mut restart = Restart::new(0, 0, vec![0.0; start.cells], 0.0);
        if start.continued {
            restart.index = 1 + start.result.curve.len() as u64;
            if let Some(best) = &start.result.best {
                restart.mean = unit_from_offsets(&best.offsets, start.env);
            }
        }
        restart.best_then = best_value(start.result);
        Cmaes {
            restart,
            sigma: start.sigma,
        }
    }
}

impl Proposer for Cmaes {
    fn seed_salt(&self) -> u64 {
        0x000C_3AE5
    }

    fn first_batch(&self, round: &Round) -> Result<u64> {
        Ok(self.restart.replay(round.seed, self.sigma)?.lambda as u64)
    }

    fn propose(&mut self, round: &Round, room: u64) -> Result<Option<Vec<Vec<f64>>>> {
        let restart = &mut self.restart;
        let (lambda, next) = match restart.next.take() {
            Some(cached) => cached,
            None => {
                let r = restart.replay(round.seed, self.sigma)?;
                (r.lambda, r.next)
            }
        };
        if lambda as u64 > room {
            restart.next = Some((lambda, next));
            return Ok(None);
        }
        Ok(Some(next))
    }

    fn learn(&mut self, scored: &mut [Scored]) {
        self.restart
            .told
            .push(scored.iter().map(|s| s.design.improvement).collect());
        // The curve and the top list see a generation in a fixed order.
        scored.sort_by(|a, b| a.design.offsets.partial_cmp(&b.design.offsets).unwrap());
    }

    /// Stall count, stopping tests, IPOP restart.
    fn recorded(&mut self, result: &SearchResult, round: &Round) -> Result<()> {
        let best_now = best_value(result);
        let restart = &mut self.restart;
        let replayed = restart.replay(round.seed, self.sigma)?;
        restart.stalled = if best_now > restart.best_then {
            0
        } else {
            restart.stalled + 1
        };
        restart.best_then = restart.best_then.max(best_now);
        if replayed.stopped || restart.stalled >= CMAES_STALL {
            let mean = match &result.best {
                Some(best) => unit_from_offsets(&best.offsets, round.env),
                None => restart.mean.clone(),
            };
            *restart = Restart::new(restart.index + 1, 2 * replayed.lambda, mean, best_now);
        } else {
            restart.next = Some((replayed.lambda, replayed.next));
        }
        Ok(())
    }

    fn boxed_clone(&self) -> Box<dyn Proposer> {
        Box::new(self.clone())
    }
}
