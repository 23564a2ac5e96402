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

    /// The running mean has settled, judged at the end of a window, in either of two ways:
    /// - steady: the means of the last `confirmations + 1` windows each differ from the next
    ///   by at most the tolerance;
    /// - unsteady (a shedding wake makes every window mean wobble by more than any useful
    ///   tolerance): over the last four windows, the mean of the newer two differs from the
    ///   mean of the older two by no more than the scatter (standard deviation) of the four.
    ///   A drift of Δ per window gives a difference of 2Δ against a scatter of 1.3Δ, so a
    ///   run still drifting is not taken for settled.
    pub fn settled(&self, confirmations: usize) -> bool {
        let n = self.samples.len();
        if n == 0 || !n.is_multiple_of(self.window) {
            return false;
        }
        let means: Vec<f64> = (0..(n / self.window).min(4))
            .filter_map(|back| self.window_mean(back))
            .collect();
        let steady = means.len() > confirmations
            && (0..confirmations)
                .all(|b| (means[b] - means[b + 1]).abs() <= self.tolerance * means[b].abs());
        let unsteady = means.len() == 4 && {
            let newer = 0.5 * (means[0] + means[1]);
            let older = 0.5 * (means[2] + means[3]);
            (newer - older).abs() <= scatter(&means)
        };
        steady || unsteady
    }

    /// Mean over the last four windows, or as many as there are (all samples before the
    /// first window is complete).
    pub fn mean(&self) -> f64 {
        let w = self.recent();
        if w.is_empty() {
            return f64::NAN;
        }
        mean(w)
    }

    /// The samples of the last four complete windows, or all samples before the first
    /// window is complete.
    fn recent(&self) -> &[f64] {
        let full = (self.samples.len() / self.window).min(4);
        if full == 0 {
            return &self.samples;
        }
        let end = self.samples.len() - self.samples.len() % self.window;
        &self.samples[end - full * self.window..end]
    }

    /// Standard error of [`Self::mean`]: with four windows, the scatter of their means over
    /// √4, which holds the slow wake oscillations; before that, from batch means of the
    /// samples (NaN with too few).
    pub fn stderr(&self) -> f64 {
        let full = self.samples.len() / self.window;
        if full >= 4 {
            let means: Vec<f64> = (0..4).filter_map(|b| self.window_mean(b)).collect();
            return scatter(&means) / 2.0;
        }
        batch_stderr(self.recent())
    }
}

/// Sample standard deviation.
fn scatter(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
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
