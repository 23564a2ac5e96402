//! The C example programs under `examples_c/` and the arguments the tests run them with:
//! the one list to extend when an example is added.

use std::path::{Path, PathBuf};
use std::process::Output;

use super::{repo_root, run, Build, Runner};

/// One example program: `examples_c/<name>.c`, run with `args`.
#[derive(Debug, Clone, Copy)]
pub struct Example {
    pub name: &'static str,
    /// Command-line arguments. `{out}` becomes the run's scratch directory and `{root}` the
    /// repository root. Keep scenes small: every example also runs under valgrind.
    pub args: &'static [&'static str],
}

/// Every example, with arguments that keep a run (also under valgrind) to seconds.
pub const EXAMPLES: &[Example] = &[
    Example {
        name: "evaluate",
        args: &["f1", "48", "3000", "2"],
    },
    Example {
        name: "lattice",
        args: &["f1", "16", "400"],
    },
    Example {
        name: "custom_heights",
        args: &["3000", "2"],
    },
    Example {
        name: "search",
        args: &["{out}/search.ckpt", "60", "2000", "24"],
    },
    Example {
        name: "train",
        args: &["{out}/policy.onnx", "128", "600"],
    },
    Example {
        name: "stream",
        args: &["{out}/particles.csv", "30", "4", "400"],
    },
    Example {
        name: "act",
        args: &[
            "{root}/tests/onnx/act_policy.safetensors",
            "5",
            "{out}/act_policy.onnx",
        ],
    },
    Example {
        name: "act_recurrent",
        args: &["{root}/tests/onnx/recurrent_policy.safetensors", "3", "20"],
    },
    Example {
        name: "timing",
        args: &["corvette-c8", "32", "500", "1", "3", "1000"],
    },
];

impl Example {
    /// `examples_c/<name>.c`.
    pub fn source(&self) -> PathBuf {
        repo_root()
            .join("examples_c")
            .join(format!("{}.c", self.name))
    }

    /// The arguments with `{out}` and `{root}` filled in.
    pub fn args_in(&self, out: &Path) -> Vec<String> {
        let root = repo_root();
        self.args
            .iter()
            .map(|a| {
                a.replace("{out}", &out.display().to_string())
                    .replace("{root}", &root.display().to_string())
            })
            .collect()
    }

    /// Compiles the example with `build` into `dir` and runs it there with `runner`.
    pub fn build_and_run(&self, build: &Build, dir: &Path, runner: Runner) -> Output {
        let exe = build.compile(&[self.source()], dir, self.name);
        run(&exe, &self.args_in(dir), dir, runner)
    }
}
