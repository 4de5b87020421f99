//! The demo as a user runs it: the binary, the embedded peer, its live view on the terminal.

use crate::common;

use std::process::Command;

/// Goal (issue #22): the demo's log lines go to its log file, never into the live view it draws on
/// standard error. With `RUST_LOG=info` the service logs from its start, so the file cannot be empty.
#[test]
fn the_demo_writes_its_log_lines_to_its_log_file_not_into_the_view() {
    let log = common::temp_path("demo.log");
    let out = Command::new(env!("CARGO_BIN_EXE_hobtwin"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["demo", "--speed", "300", "--log"])
        .arg(&log)
        .env("RUST_LOG", "info")
        .output()
        .expect("the hobtwin binary starts");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("log lines go to"),
        "the demo names its log file: {stderr}"
    );
    assert!(
        stderr.contains("view: open http://127.0.0.1:") && stderr.contains("?hob=demo"),
        "the demo prints its web view's address: {stderr}"
    );
    // Without the colours a terminal would get: " INFO " in the file, "INFO" between escapes here.
    for level in ["INFO", "WARN", "ERROR"] {
        assert!(!stderr.contains(level), "a log line in the view: {stderr}");
    }
    let logged = std::fs::read_to_string(&log).expect("the log file");
    assert!(logged.contains(" INFO "), "the log lines are in the file: {logged:?}");
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("final: core"),
        "the demo's summary"
    );
}
