//! The `threadcam` binary's argument handling (no device needed).

use std::process::Command;

fn threadcam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_threadcam"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn every_subcommand_has_help() {
    for sub in ["info", "config", "capture", "stats", "demo"] {
        let out = threadcam(&[sub, "--help"]);
        assert!(out.status.success(), "{sub} --help");
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

#[test]
fn a_missing_port_is_bad_input_with_a_one_line_reason() {
    let out = threadcam(&["info", "--port", "/dev/threadcam-none"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("does not exist"), "{err}");
}

#[test]
fn malformed_arguments_are_bad_input() {
    let out = threadcam(&["config", "set", "--port", "/dev/null", "--roi", "1,2,3"]);
    assert_eq!(out.status.code(), Some(2));
    let out = threadcam(&[
        "capture",
        "--port",
        "/dev/null",
        "--inject",
        "/nonexistent.png",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.png"));
}
