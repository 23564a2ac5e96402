//! Which compiled lattice step runs: chosen once per lattice from the CPU's features.
//!
//! libaero ships as one binary for any x86-64, so the step is compiled for the baseline
//! instruction set and again with AVX2 and FMA, and the faster one the CPU supports is used.
//! `AERO_LATTICE_KERNEL=baseline` forces the baseline step, e.g. to compare bits with a run on
//! an older machine.

use std::fmt;

/// A compiled variant of the lattice step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Baseline x86-64 (SSE2) or the target's default instruction set; separate multiply
    /// and add.
    Baseline,
    /// AVX2 with fused multiply-add: 8 cells per instruction, one rounding per multiply-add.
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
}

impl Kernel {
    /// The fastest kernel this CPU runs, unless `AERO_LATTICE_KERNEL=baseline` asks for the
    /// baseline one.
    pub fn detect() -> Kernel {
        if std::env::var("AERO_LATTICE_KERNEL").is_ok_and(|v| v == "baseline") {
            return Kernel::Baseline;
        }
        Self::fastest()
    }

    /// The fastest kernel this CPU runs.
    pub fn fastest() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            return Kernel::Avx2Fma;
        }
        Kernel::Baseline
    }
}

impl fmt::Display for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Kernel::Baseline => "baseline",
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => "avx2+fma",
        })
    }
}
