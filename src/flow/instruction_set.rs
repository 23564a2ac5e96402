//! Which compiled lattice step runs: chosen once per lattice from the CPU's features.
//!
//! libaero ships as one binary for any x86-64, so the step is compiled for the baseline
//! instruction set and again with AVX2 and FMA, and the faster one the CPU supports is used.
//! `AERO_LATTICE_KERNEL=baseline` forces the baseline step, e.g. to compare bits with a run on
//! an older machine.

use std::fmt;

use crate::{Error, Result};

/// A compiled variant of the lattice step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InstructionSet {
    /// Baseline x86-64 (SSE2) or the target's default instruction set; separate multiply
    /// and add (`AERO_LATTICE_KERNEL=baseline`).
    Baseline,
    /// AVX2 with fused multiply-add: 8 cells per instruction, one rounding per multiply-add
    /// (`AERO_LATTICE_KERNEL=avx2`).
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
}

impl InstructionSet {
    /// The kernel `AERO_LATTICE_KERNEL` asks for: unset, empty or `auto` for the fastest
    /// this CPU runs, `baseline`, or `avx2` (an error where the CPU lacks AVX2 or FMA).
    pub fn from_env() -> Result<InstructionSet> {
        match std::env::var("AERO_LATTICE_KERNEL") {
            Err(_) => Ok(Self::fastest()),
            Ok(v) => Self::named(&v),
        }
    }

    /// The kernel called `name` (`auto`, `baseline`, `avx2`; empty means `auto`).
    pub fn named(name: &str) -> Result<InstructionSet> {
        match name.trim() {
            "" | "auto" => Ok(Self::fastest()),
            "baseline" => Ok(InstructionSet::Baseline),
            "avx2" => match Self::fastest() {
                InstructionSet::Baseline => Err(Error::Unsupported(
                    "AERO_LATTICE_KERNEL=avx2: this CPU lacks AVX2 or FMA; use baseline or auto"
                        .into(),
                )),
                k => Ok(k),
            },
            other => Err(Error::invalid(format!(
                "AERO_LATTICE_KERNEL must be auto, baseline or avx2, got {other:?}"
            ))),
        }
    }

    /// The fastest kernel this CPU runs.
    pub fn fastest() -> InstructionSet {
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            return InstructionSet::Avx2Fma;
        }
        InstructionSet::Baseline
    }
}

impl fmt::Display for InstructionSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            InstructionSet::Baseline => "baseline",
            #[cfg(target_arch = "x86_64")]
            InstructionSet::Avx2Fma => "avx2+fma",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_names_are_checked() {
        assert_eq!(
            InstructionSet::named("baseline").unwrap(),
            InstructionSet::Baseline
        );
        assert_eq!(
            InstructionSet::named("").unwrap(),
            InstructionSet::fastest()
        );
        assert_eq!(
            InstructionSet::named("auto").unwrap(),
            InstructionSet::fastest()
        );
        let e = InstructionSet::named("avx512").unwrap_err().to_string();
        assert!(e.contains("auto, baseline or avx2"), "{e}");
        match InstructionSet::named("avx2") {
            Ok(k) => assert_ne!(k, InstructionSet::Baseline),
            Err(e) => assert!(e.to_string().contains("lacks AVX2")),
        }
    }
}
