//! Compiles the C# bindings (`bindings/csharp/Runtime/Aero.cs`) with a console smoke program
//! under Mono and runs it against the library built with these tests: struct layouts against
//! the C compiler, every header function declared, and a real session (preset, run, step,
//! particles, heights, policy, error paths).

mod bindings_support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use bindings_support as support;

fn csharp_dir() -> PathBuf {
    support::repo().join("bindings/csharp")
}

/// Compiles Aero.cs + the smoke program into `dir/Smoke.exe` and puts the library beside it.
fn build_smoke(dir: &Path) -> Option<PathBuf> {
    if !support::tool_runs("mcs", "--version") || !support::tool_runs("mono", "--version") {
        support::missing("Mono is not installed (Debian: mono-mcs mono-runtime)");
        return None;
    }
    let exe = dir.join("Smoke.exe");
    let out = support::run(
        Command::new("mcs")
            .arg("-warnaserror+")
            .arg(format!("-out:{}", exe.display()))
            .arg(csharp_dir().join("Runtime/Aero.cs"))
            .arg(csharp_dir().join("Tests~/Smoke.cs")),
    );
    assert!(out.status.success(), "mcs failed");
    let lib = support::library();
    std::fs::copy(&lib, dir.join(lib.file_name().unwrap())).expect("copy libaero next to the exe");
    Some(exe)
}

fn mono(exe: &Path, args: &[&str]) -> std::process::Output {
    let dir = exe.parent().unwrap();
    let mut cmd = Command::new("mono");
    cmd.arg(exe).args(args).env("LD_LIBRARY_PATH", dir).env(
        "AERO_HEADER_FUNCTIONS",
        support::header_functions().join(","),
    );
    if let Some(py) = support::python() {
        if let Some(ort) = support::ort_library(&py) {
            cmd.env("ORT_DYLIB_PATH", ort);
        }
    }
    support::run(&mut cmd)
}

#[test]
fn csharp_declares_every_header_function() {
    let source = std::fs::read_to_string(csharp_dir().join("Runtime/Aero.cs")).unwrap();
    let functions = support::header_functions();
    assert!(
        functions.len() >= 15,
        "header parse found only {functions:?}"
    );
    let missing: Vec<_> = functions
        .iter()
        .filter(|f| !source.contains(&format!(" {f}(")) || !source.contains("extern"))
        .collect();
    assert!(
        missing.is_empty(),
        "Aero.cs has no [DllImport] for {missing:?}"
    );
}

#[test]
fn csharp_struct_layouts_match_the_c_compiler() {
    let dir = support::scratch("csharp-layout");
    let Some(exe) = build_smoke(&dir) else { return };
    let out = mono(&exe, &["layout"]);
    assert!(out.status.success(), "Smoke.exe layout failed");
    let all = String::from_utf8(out.stdout).unwrap();
    // Structs the header does not have yet (their functions arrive in later merges) are left
    // out; every struct the header has must be there (checked below).
    let header = std::fs::read_to_string(support::repo().join("include/aero.h")).unwrap();
    let listing: String = all
        .lines()
        .filter(|line| {
            let ty = line.split(['.', ' ']).next().unwrap_or_default();
            let present = header.contains(&format!("}} {ty};"));
            if !present {
                println!("not in aero.h yet, layout not compared: {line}");
            }
            present
        })
        .map(|line| format!("{line}\n"))
        .collect();
    // "AeroX sizeof N" / "AeroX.field offsetof N" → a C program printing the same lines.
    let mut expected = BTreeMap::new();
    let mut c = String::from(
        "#include <stddef.h>\n#include <stdio.h>\n#include \"aero.h\"\nint main(void) {\n",
    );
    for line in listing.lines() {
        let parts: Vec<_> = line.split_whitespace().collect();
        let [what, kind, value] = parts[..] else {
            panic!("bad layout line {line:?}")
        };
        expected.insert(format!("{what} {kind}"), value.to_string());
        match kind {
            "sizeof" => c.push_str(&format!(
                "  printf(\"{what} sizeof %zu\\n\", sizeof({what}));\n"
            )),
            "offsetof" => {
                let (ty, field) = what.split_once('.').unwrap();
                c.push_str(&format!(
                    "  printf(\"{what} offsetof %zu\\n\", offsetof({ty}, {field}));\n"
                ));
            }
            _ => panic!("bad layout line {line:?}"),
        }
    }
    c.push_str("  return 0;\n}\n");
    assert!(expected.len() > 30, "too few layout lines: {listing}");
    let src = dir.join("layout.c");
    std::fs::write(&src, c).unwrap();
    let bin = dir.join("layout");
    let cc = support::run(
        Command::new("cc")
            .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-o"])
            .arg(&bin)
            .arg(&src)
            .arg("-I")
            .arg(support::repo().join("include")),
    );
    assert!(
        cc.status.success(),
        "C layout program failed to compile (a C# field the header lacks?)"
    );
    let got = support::run(&mut Command::new(&bin));
    let c_listing = String::from_utf8(got.stdout).unwrap();
    assert_eq!(listing.trim(), c_listing.trim(), "C# and C layouts differ");
    // Every struct of the header has a C# twin of the same size.
    for line in header.lines() {
        if let Some(rest) = line.trim().strip_prefix("} ") {
            let name = rest.trim_end_matches(';').trim();
            if name.starts_with("Aero") {
                assert!(
                    expected.contains_key(&format!("{name} sizeof")),
                    "struct {name} has no C# counterpart in Aero.cs"
                );
            }
        }
    }
}

#[test]
fn csharp_smoke_program_runs_under_mono() {
    let dir = support::scratch("csharp-smoke");
    let Some(exe) = build_smoke(&dir) else { return };
    // A small trained policy the onnx tests ship as a fixture.
    let policy = support::repo().join("tests/onnx/act_policy.safetensors");
    assert!(policy.is_file(), "{} is missing", policy.display());
    let out = mono(
        &exe,
        &["run", policy.to_str().unwrap(), dir.to_str().unwrap()],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "smoke program failed:\n{text}");
    assert!(text.contains("smoke: all checks passed"));
    assert!(!text.contains("FAIL"));
    if support::require_all() {
        assert!(
            !text.contains("skip ONNX Runtime"),
            "AERO_TEST_ALL=1 needs ONNX Runtime for the C# policy round trip"
        );
    }
}
