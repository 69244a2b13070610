//! A GPU test that finds no adapter is skipped loudly and counted in a line printed after the
//! harness's summary, so that a run on a machine without a GPU says how much it did not test.

use crate::common::assert_says;
use crate::common::skips;

/// Runs one GPU test of this binary in a child, its adapter made impossible to find.
fn run_without_an_adapter(test: &str) -> std::process::Output {
    std::process::Command::new(std::env::current_exe().unwrap())
        .args([test, "--exact", "--test-threads", "1"])
        .env("WGPU_ADAPTER_NAME", "an adapter no machine has")
        .env_remove("MAGSWARM_REQUIRE_GPU")
        .output()
        .unwrap()
}

#[test]
fn a_gpu_test_without_an_adapter_is_counted_as_skipped_after_the_summary() {
    let o = run_without_an_adapter("far_field_accuracy::gpu_far_field_on_the_same_points");
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{out}\n{err}");
    assert_says(&out, &["1 passed"]);
    let line = skips::summary(&["gpu_far_field_on_the_same_points".to_string()]);
    assert!(err.contains(&line), "no `{line}` in:\n{err}");
    assert_says(&err, &["1 GPU test(s) SKIPPED"]);
}

#[test]
fn a_gpu_test_with_its_adapter_prints_no_skip_count() {
    // The same test with the adapter the environment gives: nothing skipped, no count. Without
    // an adapter at all (a machine with no GPU and MAGSWARM_REQUIRE_GPU unset) it skips, and
    // then the count must say 1.
    let o = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "far_field_accuracy::gpu_far_field_on_the_same_points",
            "--exact",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let skipped = err.contains("SKIPPED, no GPU adapter");
    assert_eq!(
        err.contains("1 GPU test(s) SKIPPED"),
        skipped,
        "the count disagrees with the test's own line:\n{err}"
    );
}
