//! Random search as an ask/tell proposer: candidates uniform in the unit box, in batches of
//! [`RANDOM_BATCH`], each batch drawn from its own stream.

use super::ask_tell::{Proposer, Round};
use super::{Scored, RANDOM_BATCH};
use crate::design::measure::mix64;
use crate::design::rng::SplitMix;
use crate::Result;

/// The random-search proposer (it keeps no state: batch `k` depends on the seed and `k`).
#[derive(Debug, Clone)]
pub(super) struct Random;

impl Proposer for Random {
    fn seed_salt(&self) -> u64 {
        0x5EA2C4
    }

    fn first_batch(&self, _round: &Round) -> Result<u64> {
        Ok(1)
    }

    fn propose(&mut self, round: &Round, room: u64) -> Result<Option<Vec<Vec<f64>>>> {
        if room == 0 {
            return Ok(None);
        }
        let size = (RANDOM_BATCH as u64).min(room) as usize;
        let mut rng = SplitMix::new(mix64(round.seed ^ 0x5241_4E44_4F4D) ^ mix64(round.index));
        Ok(Some(
            (0..size)
                .map(|_| (0..round.cells).map(|_| rng.uniform(-1.0, 1.0)).collect())
                .collect(),
        ))
    }

    fn learn(&mut self, _scored: &mut [Scored]) {}

    fn boxed_clone(&self) -> Box<dyn Proposer> {
        Box::new(self.clone())
    }
}
