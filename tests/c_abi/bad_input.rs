//! Bad input through the C ABI (`tests/common/c/bad_input.c`): NULL pointers, short and
//! mismatched buffers, uninitialised and out-of-range definitions, NaN, unknown names,
//! non-UTF-8 strings. Each gives its status and a message, never a crash, and leaves
//! out-parameters untouched. Also run under AddressSanitizer+UBSan and valgrind.

use crate::common;

use common::{c_test_source, have_tools, run, scratch_dir, stdout, Build, Runner, Sanitizer};

fn check(test: &str, sanitizer: Sanitizer, runner: Runner, tools: &[&str]) {
    if !have_tools(test, tools) {
        return;
    }
    let dir = scratch_dir(test);
    let exe = Build::c99().sanitized(sanitizer).compile(
        &[c_test_source("bad_input.c")],
        &dir,
        "bad_input",
    );
    let out = run(&exe, &[], &dir, runner);
    assert!(stdout(&out).contains(", 0 failures"), "{}", stdout(&out));
}

#[test]
fn bad_input_gives_statuses_and_messages() {
    check(
        "bad_input",
        Sanitizer::None,
        Runner::Direct(Sanitizer::None),
        &["gcc"],
    );
}

#[test]
fn bad_input_is_clean_under_asan_and_ubsan() {
    let asan = Sanitizer::AddressUndefined;
    check("bad_input_asan", asan, Runner::Direct(asan), &["gcc"]);
}

#[test]
fn bad_input_is_clean_under_valgrind() {
    check(
        "bad_input_valgrind",
        Sanitizer::None,
        Runner::Valgrind,
        &["gcc", "valgrind"],
    );
}
