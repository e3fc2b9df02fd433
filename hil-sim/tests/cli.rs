//! `threadcam-sim serve` as a process: prints the port, makes the --link symlink,
//! serves, and exits when asked.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[test]
fn serve_prints_the_port_links_it_and_exits_on_stdin_close() {
    let link = std::env::temp_dir().join(format!("threadcam-sim-test-{}", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_threadcam-sim"))
        .args([
            "serve",
            "--sensor",
            "64x48",
            "--exit-on-stdin-close",
            "--link",
        ])
        .arg(&link)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port = std::path::PathBuf::from(line.trim());
    assert!(port.starts_with("/dev/pts"), "{port:?}");
    assert_eq!(std::fs::read_link(&link).unwrap(), port);
    drop(child.stdin.take());
    let status = child.wait().unwrap();
    assert!(status.success());
    assert!(!link.exists(), "symlink removed on exit");
}

#[test]
fn bad_fault_spec_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_threadcam-sim"))
        .args(["serve", "--fault", "drop=3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("probability"));
}

#[test]
fn render_blur_model_psf_is_recorded_in_the_truth() {
    let dir = std::env::temp_dir().join(format!("threadcam-sim-psf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (png, truth) = (dir.join("p.png"), dir.join("p.json"));
    let out = Command::new(env!("CARGO_BIN_EXE_threadcam-sim"))
        .args([
            "render",
            "--width",
            "96",
            "--height",
            "64",
            "--mm-per-px",
            "0.036",
            "--blur-px",
            "1.5",
            "--centre-px",
            "48,400",
            "--view",
            "flat",
            "--blur-model",
            "psf",
            "--out",
        ])
        .arg(&png)
        .arg("--truth")
        .arg(&truth)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = std::fs::read_to_string(&truth).unwrap();
    assert!(
        t.contains("\"blur_model\": \"psf\""),
        "truth records the model"
    );
    let bad = Command::new(env!("CARGO_BIN_EXE_threadcam-sim"))
        .args(["render", "--blur-model", "gauss", "--out"])
        .arg(dir.join("x.png"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}
