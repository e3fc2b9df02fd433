//! The two binaries together, as a user runs them: `threadcam-sim serve` on a pty and
//! `threadcam` subcommands against it, JSON parsed and checked.

mod common;

use common::bin;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn serve() -> common::ServedSim {
    common::serve_cli(&["--sensor", "320x240"])
}

fn threadcam(port: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(bin("threadcam"))
        .arg(args[0])
        .args(&args[1..])
        .arg("--port")
        .arg(port)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(port: &Path, args: &[&str]) -> Value {
    let mut a = args.to_vec();
    a.push("--json");
    let (code, out, err) = threadcam(port, &a);
    assert_eq!(code, Some(0), "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"))
}

#[test]
fn info_config_capture_and_stats_through_the_cli() {
    let sim = serve();
    let info = json(&sim.1, &["info"]);
    assert_eq!(info["board"], "threadcam-sim");
    assert_eq!(info["sensor_width"], 320);

    let c = json(
        &sim.1,
        &[
            "config",
            "set",
            "--roi",
            "10,20,200,100",
            "--threshold",
            "fixed:99",
            "--flank-angle",
            "55",
        ],
    );
    assert_eq!(c["roi"]["width"], 200);
    assert_eq!(c["threshold"]["Fixed"]["level"], 99);
    assert_eq!(c["vision"]["flank_angle_mdeg"], 55_000);
    assert_eq!(json(&sim.1, &["config", "get"]), c);

    // Out of range: refused on the host before sending, exit 2, nothing changed.
    let (code, _, err) = threadcam(&sim.1, &["config", "set", "--roi", "300,0,100,100"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("ROI"), "{err}");
    assert_eq!(json(&sim.1, &["config", "get"]), c);

    let f = json(&sim.1, &["capture"]);
    assert_eq!(f["source"], "Sensor");
    assert_eq!(f["stats"]["pixels"], 200 * 100);
    assert_eq!(f["threshold"], 99);
    let frames = json(&sim.1, &["capture", "--count", "3"]);
    assert_eq!(frames.as_array().unwrap().len(), 3);

    let s = json(&sim.1, &["stats"]);
    assert_eq!(s["frames_from_sensor"], 4);
    assert_eq!(
        s["configs_rejected"], 0,
        "the bad ROI never reached the device"
    );
}

#[test]
fn an_image_file_is_injected_over_the_link() {
    let sim = serve();
    json(&sim.1, &["config", "set", "--roi", "full"]);
    let dir = std::env::temp_dir().join(format!("threadcam-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("frame.png");
    let img = image::GrayImage::from_fn(300, 50, |x, _| {
        image::Luma([if x < 100 { 10 } else { 240 }])
    });
    img.save(&png).unwrap();
    let f = json(&sim.1, &["capture", "--inject", png.to_str().unwrap()]);
    assert_eq!(f["source"], "Injected");
    assert_eq!(f["stats"]["min"], 10);
    assert_eq!(f["stats"]["max"], 240);
    assert_eq!(f["stats"]["pixels"], 15_000);
    // A file that is not an image: exit 2, one line.
    let bad = dir.join("bad.png");
    std::fs::write(&bad, b"not a png").unwrap();
    let (code, _, err) = threadcam(&sim.1, &["capture", "--inject", bad.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert_eq!(err.lines().count(), 1, "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn demo_measures_the_rod_and_runs_the_whole_round_trip() {
    let dir = std::env::temp_dir().join(format!("threadcam-demo-{}", std::process::id()));
    let out = Command::new(bin("threadcam"))
        .args([
            "demo",
            "--sensor",
            "1400x900",
            "--protocol-tour",
            "--out-dir",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for step in [
        "handshake",
        "measured from the device's features",
        "verdict (api-11b-1-1/16): PASS",
        "error against the renderer's exact truth",
        "overlay: ",
        "configuration set and read back",
        "sensor capture",
        "injected frame",
        "device counters",
    ] {
        assert!(stdout.contains(step), "missing {step:?} in\n{stdout}");
    }
    for f in ["rod.png", "rod.json", "overlay.png", "measurement.json"] {
        assert!(dir.join(f).exists(), "{f} not written");
    }
    let _ = std::fs::remove_dir_all(dir);
}
