//! A shared `const AeroModel*` used by tunnels on several pthreads at once
//! (`tests/common/c/threads.c`): every thread's metrics equal the single-threaded reference
//! of its seed, under ThreadSanitizer, AddressSanitizer+UBSan and valgrind.

use crate::common;

use common::{c_test_source, have_tools, run, scratch_dir, stdout, Build, Runner, Sanitizer};

fn check(test: &str, sanitizer: Sanitizer, runner: Runner, tools: &[&str]) {
    if !have_tools(test, tools) {
        return;
    }
    let dir = scratch_dir(test);
    let exe =
        Build::c99()
            .sanitized(sanitizer)
            .compile(&[c_test_source("threads.c")], &dir, "threads");
    let args = ["8".to_string(), "3000".to_string()];
    let out = run(&exe, &args, &dir, runner);
    assert!(
        stdout(&out).contains("8 threads shared one model: 0 failures"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn shared_model_across_threads_under_tsan() {
    let tsan = Sanitizer::Thread;
    check("threads_tsan", tsan, Runner::Direct(tsan), &["gcc"]);
}

#[test]
fn shared_model_across_threads_under_asan() {
    let asan = Sanitizer::AddressUndefined;
    check("threads_asan", asan, Runner::Direct(asan), &["gcc"]);
}

#[test]
fn shared_model_across_threads_under_valgrind() {
    let plain = Sanitizer::None;
    check(
        "threads_valgrind",
        plain,
        Runner::Valgrind,
        &["gcc", "valgrind"],
    );
}
