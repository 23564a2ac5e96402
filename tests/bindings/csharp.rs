//! Compiles the C# bindings (`bindings/csharp/Runtime/Aero.cs`) with a console smoke program
//! under Mono and runs it against the library built with these tests: struct layouts against
//! the C compiler, every header function declared, and a real session (preset, run, step,
//! particles, heights, policy, error paths).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::bindings as support;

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
            let present =
                header.contains(&format!("}} {ty};")) || header.contains(&format!("#define {ty} "));
            if !present {
                println!("not in aero.h yet, layout not compared: {line}");
            }
            present
        })
        .map(|line| format!("{line}\n"))
        .collect();
    // "AeroX sizeof N" / "AeroX.field offsetof N" / "AERO_X value N" → a C program printing the
    // same lines.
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
            "value" => c.push_str(&format!(
                "  printf(\"{what} value %u\\n\", (unsigned){what});\n"
            )),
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

/// The C# files of a folder of the package (recursively), sorted.
fn cs_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(cs_files(&path));
        } else if path.extension().is_some_and(|e| e == "cs") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// The Unity samples compile against stand-in UnityEngine and ML-Agents types (with and
/// without the ML-Agents define), and the DesignAgent sample plays an episode under Mono.
#[test]
fn unity_samples_compile_against_stubs_and_the_agent_runs() {
    if !support::tool_runs("mcs", "--version") || !support::tool_runs("mono", "--version") {
        return support::missing("Mono is not installed (Debian: mono-mcs mono-runtime)");
    }
    let dir = support::scratch("csharp-samples");
    let package = csharp_dir();
    let samples = cs_files(&package.join("Samples~"));
    assert!(samples.len() >= 3, "samples: {samples:?}");
    let stubs = package.join("Tests~/Stubs");

    // Without ML-Agents (AERO_MLAGENTS unset) the agent sample compiles to nothing.
    let out = support::run(
        Command::new("mcs")
            .args(["-warnaserror+", "-langversion:7.2", "-target:library"])
            .arg(format!("-out:{}", dir.join("NoMlAgents.dll").display()))
            .arg(package.join("Runtime/Aero.cs"))
            .args(&samples)
            .arg(stubs.join("UnityEngine.cs")),
    );
    assert!(
        out.status.success(),
        "samples without ML-Agents do not compile"
    );

    let exe = dir.join("SamplesCheck.exe");
    let out = support::run(
        Command::new("mcs")
            // `in` parameters (Agent.Heuristic) need C# 7.2; Unity compiles C# 9.
            .args(["-warnaserror+", "-langversion:7.2", "-define:AERO_MLAGENTS"])
            .arg(format!("-out:{}", exe.display()))
            .arg(package.join("Runtime/Aero.cs"))
            .args(&samples)
            .arg(stubs.join("UnityEngine.cs"))
            .arg(stubs.join("MLAgents.cs"))
            .arg(package.join("Tests~/SamplesCheck.cs")),
    );
    assert!(
        out.status.success(),
        "samples with ML-Agents do not compile"
    );
    let lib = support::library();
    std::fs::copy(&lib, dir.join(lib.file_name().unwrap())).unwrap();
    let out = support::run(Command::new("mono").arg(&exe).env("LD_LIBRARY_PATH", &dir));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "SamplesCheck failed:\n{text}");
    assert!(text.trim_end().ends_with(" passed, 0 failed"), "{text}");
}

/// Every file and folder Unity imports from the package (all but `~` folders and `.meta`
/// files themselves) has a `.meta` with its own GUID, so a package installed from git or a
/// tarball keeps its assets and references.
#[test]
fn every_unity_package_asset_has_a_meta_file() {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with('~') || name.starts_with('.') || name.ends_with(".meta") {
                continue;
            }
            out.push(path.clone());
            if path.is_dir() {
                walk(&path, out);
            }
        }
    }
    // The package as committed, and the files `make unity` adds (Dist~ holds their metas).
    let mut assets = Vec::new();
    walk(&csharp_dir(), &mut assets);
    assert!(assets.len() >= 5, "{assets:?}");
    let mut guids = BTreeMap::new();
    let mut check_meta = |asset: &Path, meta: &Path| {
        let text = std::fs::read_to_string(meta)
            .unwrap_or_else(|_| panic!("{} has no .meta file", asset.display()));
        assert!(
            text.starts_with("fileFormatVersion: 2\n"),
            "{}",
            meta.display()
        );
        let guid = text
            .lines()
            .find_map(|l| l.strip_prefix("guid: "))
            .unwrap_or_else(|| panic!("{} has no guid", meta.display()));
        assert!(
            guid.len() == 32 && guid.chars().all(|c| c.is_ascii_hexdigit()),
            "{}: bad guid {guid}",
            meta.display()
        );
        assert_eq!(
            asset.is_dir(),
            text.contains("folderAsset: yes"),
            "{}",
            meta.display()
        );
        if let Some(other) = guids.insert(guid.to_string(), meta.to_path_buf()) {
            panic!(
                "{} and {} share guid {guid}",
                meta.display(),
                other.display()
            );
        }
    };
    for asset in &assets {
        check_meta(asset, &PathBuf::from(format!("{}.meta", asset.display())));
    }
    let plugins = csharp_dir().join("Dist~");
    for (asset, is_dir) in [
        ("LICENSE.md", false),
        ("CHANGELOG.md", false),
        ("Plugins", true),
        ("Plugins/x86_64", true),
        ("Plugins/x86_64/libaero.so", false),
        ("Plugins/x86_64/aero.dll", false),
    ] {
        let meta = plugins.join(format!("{asset}.meta"));
        let stand_in = if is_dir {
            plugins.clone()
        } else {
            meta.clone()
        };
        check_meta(&stand_in, &meta);
    }
    for (library, os) in [("libaero.so", "Linux"), ("aero.dll", "Windows")] {
        let meta = std::fs::read_to_string(plugins.join(format!("Plugins/x86_64/{library}.meta")))
            .unwrap();
        assert!(meta.contains("PluginImporter:"), "{library}.meta");
        assert!(
            meta.contains(&format!("OS: {os}")),
            "{library}.meta: editor OS {os}"
        );
    }
}
