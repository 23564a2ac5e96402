//! `include/aero.h`: regenerated with the pinned cbindgen and compared with the committed
//! file; compiled as C99 and C++17 and included twice; the version macros agree with the
//! library at run time.

use crate::common;

use common::{c_test_source, have_tools, run, scratch_dir, Build, Runner, Sanitizer};

fn generate_header() -> String {
    let root = common::repo_root();
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(root.join("src/ffi/mod.rs"))
        .generate()
        .expect("cbindgen generates the header");
    let mut text = Vec::new();
    bindings.write(&mut text);
    String::from_utf8(text).expect("header is UTF-8")
}

/// Fails on any difference between the committed header and what the sources generate.
/// `AERO_UPDATE_HEADER=1` (`make header`) rewrites the committed file instead.
#[test]
fn committed_header_matches_the_sources() {
    let path = common::include_dir().join("aero.h");
    let generated = generate_header();
    if std::env::var("AERO_UPDATE_HEADER").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &generated).expect("write include/aero.h");
        eprintln!("wrote {}", path.display());
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != generated {
        let line = committed
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| committed.lines().count().min(generated.lines().count()));
        panic!(
            "include/aero.h is out of date with src/ffi (first difference at line {}): run \
             `make header` and commit the result.\n--- committed\n{}\n--- generated\n{}",
            line + 1,
            committed.lines().nth(line).unwrap_or("<end of file>"),
            generated.lines().nth(line).unwrap_or("<end of file>")
        );
    }
}

#[test]
fn header_has_banner_guards_and_documented_functions() {
    let header = generate_header();
    assert!(header.contains("do not edit"));
    assert!(header.contains("#ifndef AERO_H"));
    assert!(header.contains("extern \"C\" {"));
    for name in [
        "AERO_VERSION_MAJOR",
        "AERO_VERSION_NUMBER",
        "AERO_ERROR_PANIC",
    ] {
        assert!(
            header.contains(&format!("#define {name} ")),
            "{name} missing"
        );
    }
    // Every function declaration is preceded by a doc comment.
    let lines: Vec<&str> = header.lines().collect();
    let mut functions = 0;
    for (k, line) in lines.iter().enumerate() {
        let declares = line.contains(" aero_") && line.contains('(') && !line.starts_with(' ');
        if declares && !line.trim_start().starts_with('*') {
            functions += 1;
            let above = lines[..k]
                .iter()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap();
            assert!(above.trim_end().ends_with("*/"), "undocumented: {line}");
        }
    }
    assert!(functions >= 10, "only {functions} functions found");
}

#[test]
fn header_compiles_as_c99_and_cxx17_included_twice() {
    if !have_tools(
        "header_compiles_as_c99_and_cxx17_included_twice",
        &["gcc", "g++"],
    ) {
        return;
    }
    let dir = scratch_dir("header");
    let source = c_test_source("header_twice.c");
    let c = Build {
        compile_only: true,
        ..Build::c99()
    };
    c.compile(std::slice::from_ref(&source), &dir, "header_twice.o");
    let cxx = Build {
        compile_only: true,
        extra_flags: vec!["-x".into(), "c++".into()],
        ..Build::cxx17()
    };
    cxx.compile(&[source], &dir, "header_twice_cxx.o");
}

#[test]
fn version_macros_match_the_library() {
    if !have_tools("version_macros_match_the_library", &["gcc"]) {
        return;
    }
    let dir = scratch_dir("version");
    let exe = Build::c99().compile(&[c_test_source("version.c")], &dir, "version");
    let out = run(&exe, &[], &dir, Runner::Direct(Sanitizer::None));
    assert_eq!(
        common::stdout(&out).trim(),
        format!(
            "aero {} ({})",
            env!("CARGO_PKG_VERSION"),
            aero::ffi::AERO_VERSION_NUMBER
        )
    );
}
