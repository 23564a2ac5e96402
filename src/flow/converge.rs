//! `Monitor`: when a force time series has settled, its mean and the mean's standard error.

/// Watches one time series (say, the drag per step) for a steady running mean.
///
/// The series is cut into windows of `window` samples. It has settled when the means of the
/// last two complete windows differ by less than `tolerance` relative to the latest. The
/// reported mean and its standard error come from the last window, the error from batch
/// means (the window cut into [`Monitor::BATCHES`] batches), which accounts for the
/// correlation of successive steps as long as a batch is longer than the correlation time.
#[derive(Debug, Clone)]
pub struct Monitor {
    window: usize,
    tolerance: f64,
    samples: Vec<f64>,
}

impl Monitor {
    /// Batches per window for the standard error.
    pub const BATCHES: usize = 8;

    /// A monitor over windows of `window` samples (at least `BATCHES`).
    pub fn new(window: usize, tolerance: f64) -> Self {
        Monitor {
            window: window.max(Self::BATCHES),
            tolerance,
            samples: Vec::new(),
        }
    }

    /// Samples per window.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Adds one sample.
    pub fn push(&mut self, v: f64) {
        self.samples.push(v);
    }

    /// Forgets every sample (after the geometry changed).
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// Samples so far.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// No samples yet.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    fn window_back(&self, back: usize) -> Option<&[f64]> {
        let full = self.samples.len() / self.window;
        if full < back + 1 {
            return None;
        }
        let end = self.samples.len() - back * self.window;
        Some(&self.samples[end - self.window..end])
    }

    fn window_mean(&self, back: usize) -> Option<f64> {
        self.window_back(back)
            .map(|w| w.iter().sum::<f64>() / w.len() as f64)
    }

    /// Relative change between the means of the last two windows, if there are two.
    pub fn change(&self) -> Option<f64> {
        let (last, prev) = (self.window_mean(0)?, self.window_mean(1)?);
        Some(if last != 0.0 {
            ((last - prev) / last).abs()
        } else {
            (last - prev).abs()
        })
    }

    /// The running mean has settled: at the end of a window, the means of the last
    /// `confirmations + 1` windows each differ from the next by at most the tolerance, or by
    /// no more than their own noise (twice the standard error of the difference, from batch
    /// means). The second test is what lets an unsteady flow, whose shedding makes every
    /// window mean wobble by more than any useful tolerance, count as converged once its
    /// mean no longer drifts.
    pub fn settled(&self, confirmations: usize) -> bool {
        let n = self.samples.len();
        if n == 0 || !n.is_multiple_of(self.window) || n / self.window < confirmations + 1 {
            return false;
        }
        (0..confirmations).all(
            |back| match (self.window_back(back), self.window_back(back + 1)) {
                (Some(last), Some(prev)) => {
                    let (l, p) = (mean(last), mean(prev));
                    let noise = (batch_stderr(last).powi(2) + batch_stderr(prev).powi(2)).sqrt();
                    (l - p).abs() <= (self.tolerance * l.abs()).max(2.0 * noise)
                }
                _ => false,
            },
        )
    }

    /// Mean over the last window (or all samples if there is not yet a full one).
    pub fn mean(&self) -> f64 {
        let w = self.last_window();
        if w.is_empty() {
            return f64::NAN;
        }
        w.iter().sum::<f64>() / w.len() as f64
    }

    fn last_window(&self) -> &[f64] {
        let n = self.samples.len().min(self.window);
        &self.samples[self.samples.len() - n..]
    }

    /// Standard error of [`Self::mean`] from batch means; NaN with too few samples.
    pub fn stderr(&self) -> f64 {
        batch_stderr(self.last_window())
    }
}

fn mean(w: &[f64]) -> f64 {
    w.iter().sum::<f64>() / w.len() as f64
}

/// Standard error of the mean of `w` from [`Monitor::BATCHES`] batch means.
fn batch_stderr(w: &[f64]) -> f64 {
    let b = Monitor::BATCHES;
    let len = w.len() / b;
    if len == 0 {
        return f64::NAN;
    }
    let means: Vec<f64> = (0..b).map(|k| mean(&w[k * len..(k + 1) * len])).collect();
    let m = mean(&means);
    let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (b - 1) as f64;
    (var / b as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settles_on_a_constant_and_not_on_a_ramp() {
        let mut m = Monitor::new(16, 1e-3);
        (0..64).for_each(|_| m.push(2.0));
        assert!(m.settled(2));
        assert_eq!(m.mean(), 2.0);
        assert_eq!(m.stderr(), 0.0);
        let mut r = Monitor::new(16, 1e-3);
        (0..64).for_each(|i| r.push(i as f64));
        assert!(!r.settled(1));
    }
}
