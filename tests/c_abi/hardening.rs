//! Hostile use of the C ABI (`tests/common/c/hardening.c`): nested and cross-thread calls on
//! a trainer from its progress callback (freeing it there included), calls on an environment
//! or a policy from a second thread while another call runs (`AERO_ERROR_BUSY`), cancelling a
//! tunnel run from another thread, sizes that used to abort the host, non-finite heights and
//! writes to a device node, each with its expected status, plain, under
//! AddressSanitizer+UBSan and under valgrind. Nothing may reach the host's stderr.

use crate::common;

use common::{c_test_source, have_tools, run, scratch_dir, stdout, Build, Runner, Sanitizer};

fn check(test: &str, sanitizer: Sanitizer, runner: Runner, tools: &[&str]) {
    if !have_tools(test, tools) {
        return;
    }
    let dir = scratch_dir(test);
    let exe = Build::c99().sanitized(sanitizer).compile(
        &[c_test_source("hardening.c")],
        &dir,
        "hardening",
    );
    if matches!(runner, Runner::Valgrind) {
        // valgrind runs one thread at a time, and by default lets the busy thread keep
        // running: the second thread would never meet a call in progress.
        std::env::set_var("VALGRIND_OPTS", "--fair-sched=yes");
    }
    let out = run(&exe, &[dir.display().to_string()], &dir, runner);
    let text = stdout(&out);
    assert!(text.contains("hardening: 0 failures"), "{text}");
    assert!(!text.contains("FAIL"), "{text}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.trim().is_empty(),
        "the library wrote to stderr: {stderr}"
    );
}

#[test]
fn hostile_calls_give_statuses() {
    let plain = Sanitizer::None;
    check("hardening_plain", plain, Runner::Direct(plain), &["gcc"]);
}

#[test]
fn hostile_calls_are_clean_under_asan_and_ubsan() {
    let asan = Sanitizer::AddressUndefined;
    check("hardening_asan", asan, Runner::Direct(asan), &["gcc"]);
}

#[test]
fn hostile_calls_are_clean_under_valgrind() {
    let plain = Sanitizer::None;
    check(
        "hardening_valgrind",
        plain,
        Runner::Valgrind,
        &["gcc", "valgrind"],
    );
}
