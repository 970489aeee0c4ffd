//! The one proptest runner of the fuzz targets: cases from `PROPTEST_CASES` (or the target's
//! default), failures kept next to the test's source, and a line of figures when done.

use proptest::strategy::Strategy;
use proptest::test_runner::{Config, FileFailurePersistence, TestCaseError, TestRunner};
use std::time::Instant;

/// Runs `test` on `cases` values of `strategy` (a failure panics, naming `name`; its seed is
/// kept in `proptest-regressions/` beside `source`, the caller's `file!()`), then prints the
/// cases, the time and `summary()`.
pub fn run<S: Strategy>(
    source: &'static str,
    name: &str,
    cases: u32,
    strategy: S,
    summary: impl Fn() -> String,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) {
    let mut runner = TestRunner::new(Config {
        cases,
        source_file: Some(source),
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..Config::default()
    });
    let start = Instant::now();
    if let Err(e) = runner.run(&strategy, test) {
        panic!("{name}: {e}");
    }
    eprintln!(
        "{name}: {cases} cases, 0 failures, {:.1} s; {}",
        start.elapsed().as_secs_f64(),
        summary()
    );
}
