//! `threadcam measure` as a user runs it (issue 4 items 1, 4-7): verdicts against
//! built-in tables and tolerance files, the overlay picture, CSV rows and the batch
//! summary, directories, bad input, and `--port` against the simulated device giving
//! the very numbers of the in-process pipeline.

mod common;

use common::{sim_rendered, threadcam, tmpdir};
use serde_json::Value;
use std::path::{Path, PathBuf};
use threadcam_hil_sim::render::{Scene, Truth, render};

/// The seed's rod on a small frame (0.03 mm/px, 1000 x 1100 px), or with another
/// major diameter.
fn scene(major_mm: Option<f64>) -> Scene {
    let mut s = Scene::default();
    s.camera.width = 1000;
    s.camera.height = 1100;
    s.camera.mm_per_px = 0.03;
    if let Some(d) = major_mm {
        // Keep the thread height: the minor diameter moves with the major.
        let h = 0.5 * (s.thread.major_mm - s.thread.minor_mm);
        s.thread.major_mm = d;
        s.thread.minor_mm = d - 2.0 * h;
    }
    s
}

fn frame(dir: &Path, name: &str, s: &Scene) -> (PathBuf, Truth) {
    let (img, truth) = render(s).unwrap();
    let path = dir.join(name);
    img.save(&path).unwrap();
    (path, truth)
}

fn json(args: &[&str]) -> Value {
    let (code, out, err) = threadcam(args);
    assert_eq!(code, Some(0), "threadcam {args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

#[test]
fn verdicts_pass_fail_and_indeterminate() {
    let dir = tmpdir("mcli", "verdict");
    let (good, _) = frame(&dir, "good.png", &scene(None));
    // 150 um over the 26.952 mm maximum major diameter.
    let (big, _) = frame(&dir, "big.png", &scene(Some(27.10)));
    let (good, big) = (good.to_str().unwrap(), big.to_str().unwrap());
    let std = [
        "--mm-per-px",
        "0.03",
        "--standard",
        "api-11b-1-1/16",
        "--json",
    ];

    let v = json(&[&["measure", good][..], &std].concat());
    assert_eq!(v["verdict"]["overall"], "pass", "{:#}", v["verdict"]);
    assert_eq!(v["verdict"]["standard"], "api-11b-1-1/16");
    let params: Vec<&str> = v["verdict"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["parameter"].as_str().unwrap())
        .collect();
    assert_eq!(
        params,
        [
            "major_diameter_mm",
            "minor_diameter_mm",
            "pitch_diameter_mm",
            "flank_angle_deg"
        ]
    );

    let v = json(&[&["measure", big][..], &std].concat());
    assert_eq!(v["verdict"]["overall"], "fail");
    let major = &v["verdict"]["parameters"][0];
    assert_eq!(major["status"], "fail", "{major}");

    // A file whose maximum major diameter is the measured value itself: the
    // uncertainty interval straddles the limit.
    let measured = json(&["measure", good, "--mm-per-px", "0.03", "--json"])["major_diameter_mm"]
        .as_f64()
        .unwrap();
    let tol = dir.join("edge.toml");
    std::fs::write(
        &tol,
        format!("name = \"edge\"\n[limits]\nmajor_diameter_mm = {{ max = {measured} }}\n"),
    )
    .unwrap();
    let v = json(&[
        "measure",
        good,
        "--mm-per-px",
        "0.03",
        "--tolerances",
        tol.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(
        v["verdict"]["overall"], "indeterminate",
        "{:#}",
        v["verdict"]
    );
    assert_eq!(v["verdict"]["standard"], "edge");

    // A limit 3 fit-uncertainties above the value passes on the fit statistics alone;
    // the system's own uncertainty (--system-u-um) widens the guard band past it.
    let fit = json(&["measure", good, "--mm-per-px", "0.03", "--json"]);
    let u = fit["uncertainty"]["major_diameter_mm"].as_f64().unwrap();
    let near = dir.join("near.toml");
    std::fs::write(
        &near,
        format!(
            "[limits]\nmajor_diameter_mm = {{ max = {} }}\n",
            measured + 3.0 * u + 1e-6
        ),
    )
    .unwrap();
    let args = [
        "measure",
        good,
        "--mm-per-px",
        "0.03",
        "--tolerances",
        near.to_str().unwrap(),
        "--json",
    ];
    assert_eq!(json(&args)["verdict"]["overall"], "pass");
    let wide_um = (6.0 * u * 1e3).max(1.0).to_string();
    let v = json(&[&args[..], &["--system-u-um", &wide_um]].concat());
    assert_eq!(
        v["verdict"]["overall"], "indeterminate",
        "{:#}",
        v["verdict"]
    );
    let p = &v["verdict"]["parameters"][0];
    assert!(
        (p["system_uncertainty"].as_f64().unwrap() - wide_um.parse::<f64>().unwrap() * 1e-3).abs()
            < 1e-12
    );

    // A fail is a measurement: exit 0, and the text output says it.
    let (code, out, err) = threadcam(&[
        "measure",
        big,
        "--mm-per-px",
        "0.03",
        "--standard",
        "api-11b-1-1/16",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("verdict (api-11b-1-1/16): FAIL"), "{out}");
}

#[test]
fn bad_tolerances_are_bad_input() {
    let dir = tmpdir("mcli", "badtol");
    let (good, _) = frame(&dir, "good.png", &scene(None));
    let good = good.to_str().unwrap();
    let typo = dir.join("typo.toml");
    std::fs::write(&typo, "[limits]\nmajor_diamter_mm = [1, 2]\n").unwrap();
    for (args, what) in [
        (
            vec!["--standard", "api-11b-9"],
            "unknown standard `api-11b-9`",
        ),
        (
            vec!["--tolerances", typo.to_str().unwrap()],
            "unknown parameter `major_diamter_mm`",
        ),
        (
            vec!["--tolerances", "/nonexistent.toml"],
            "/nonexistent.toml",
        ),
    ] {
        let (code, out, err) =
            threadcam(&[&["measure", good, "--mm-per-px", "0.03"][..], &args].concat());
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(out.is_empty() && err.contains(what), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    // Listing and exporting the tables; an exported table reads back.
    let (code, out, _) = threadcam(&["tolerances"]);
    assert_eq!(code, Some(0));
    for n in ["api-11b-15/16", "api-11b-1-1/16", "api-11b-1-9/16"] {
        assert!(out.contains(n), "{out}");
    }
    let (code, toml, _) = threadcam(&["tolerances", "api-11b-1-3/8", "--toml"]);
    assert_eq!(code, Some(0));
    let file = dir.join("export.toml");
    std::fs::write(&file, toml).unwrap();
    let v = json(&[
        "measure",
        good,
        "--mm-per-px",
        "0.03",
        "--tolerances",
        file.to_str().unwrap(),
        "--json",
    ]);
    // A 1-3/8 pin's limits: the 1-1/16 rod fails them.
    assert_eq!(v["verdict"]["standard"], "api-11b-1-3/8");
    assert_eq!(v["verdict"]["overall"], "fail");
}

#[test]
fn overlay_csv_summary_and_directories() {
    let dir = tmpdir("mcli", "batch");
    let images = dir.join("images");
    std::fs::create_dir_all(&images).unwrap();
    let mut truths = vec![];
    for (i, phase) in [0.0, 0.8, 1.7].into_iter().enumerate() {
        let mut s = scene(None);
        s.thread.phase_mm = phase;
        s.seed = i as u64 + 1;
        truths.push(frame(&images, &format!("rod{i}.png"), &s).1);
    }
    // Something that is not an image among them: a failed row, the rest measured.
    std::fs::write(images.join("broken.png"), b"not a png").unwrap();
    let csv = dir.join("out.csv");
    let summary = dir.join("summary.json");
    let overlay = dir.join("ov.png");
    let (code, out, err) = threadcam(&[
        "measure",
        images.to_str().unwrap(),
        "--mm-per-px",
        "0.03",
        "--standard",
        "api-11b-1-1/16",
        "--csv",
        csv.to_str().unwrap(),
        "--summary-json",
        summary.to_str().unwrap(),
        "--overlay",
        overlay.to_str().unwrap(),
    ]);
    // The broken file is bad input: exit 2, one line naming it; the others measured.
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("broken.png"), "{err}");
    assert!(
        out.contains("summary: 3 of 4 images measured; verdicts: 3 pass"),
        "{out}"
    );

    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), 5, "{text}");
    let header: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(&header[..4], ["image", "status", "verdict", "pitch_mm"]);
    // Sorted by name: broken.png first.
    assert!(rows[1].contains("broken.png,error,"), "{}", rows[1]);
    let col = |row: &str, key: &str| -> f64 {
        let i = header.iter().position(|h| *h == key).unwrap();
        row.split(',').nth(i).unwrap().parse().unwrap()
    };
    for (row, t) in rows[2..].iter().zip(&truths) {
        assert!(row.contains(",measured,pass,"), "{row}");
        assert!((col(row, "pitch_mm") - t.pitch_mm).abs() < 2e-3, "{row}");
        assert!(
            (col(row, "major_diameter_mm") - t.major_diameter_mm).abs() < 0.01,
            "{row}"
        );
    }

    let s: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["images"], 4);
    assert_eq!(s["measured"], 3);
    assert_eq!(s["verdicts"], serde_json::json!([3, 0, 0]));
    let major = s["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["parameter"] == "major_diameter_mm")
        .unwrap();
    assert_eq!(major["n"], 3);
    let (mean, sigma) = (
        major["mean"].as_f64().unwrap(),
        major["sigma"].as_f64().unwrap(),
    );
    let cpk = major["cpk"].as_f64().unwrap();
    let expect = ((26.952 - mean).min(mean - 26.624)) / (3.0 * sigma);
    assert!(
        (cpk - expect).abs() < 1e-9 * expect.abs().max(1.0),
        "{major}"
    );
    assert!(major["cp"].as_f64().unwrap() >= cpk);

    // One overlay per measured image, the image's size, with colour drawn on it.
    for i in 0..3 {
        let p = dir.join(format!("ov-rod{i}.png"));
        let img = image::open(&p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            .into_rgb8();
        assert_eq!(img.dimensions(), (1000, 1100));
        let coloured = img
            .pixels()
            .filter(|p| p.0[0] != p.0[1] || p.0[1] != p.0[2])
            .count();
        assert!(
            coloured > 5000,
            "{coloured} coloured pixels in {}",
            p.display()
        );
    }
    assert!(!dir.join("ov-broken.png").exists());

    // An empty directory is bad input.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, _, err) = threadcam(&["measure", empty.to_str().unwrap(), "--mm-per-px", "0.03"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("no image files"), "{err}");
}

/// Every key of a measurement's JSON but those that must differ between runs.
fn comparable(v: &Value) -> Value {
    let mut v = v.clone();
    for k in ["image", "elapsed_ms"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

#[test]
fn the_device_over_a_port_gives_the_in_process_numbers() {
    let dir = tmpdir("mcli", "port");
    let mut s = scene(None);
    s.camera.axis_angle_deg = 1.2;
    s.contamination.dust = 5;
    s.seed = 42;
    let (png, _) = frame(&dir, "rod.png", &s);
    let png = png.to_str().unwrap();
    let local = json(&["measure", png, "--mm-per-px", "0.03", "--json"]);

    // The simulated device's own sensor shows another scene; the injected frame
    // replaces it.
    let mut sensor = scene(None);
    sensor.seed = 3;
    let dev = sim_rendered(sensor);
    let port = dev.path().to_str().unwrap().to_string();
    let remote = json(&[
        "measure",
        "--port",
        &port,
        "--inject",
        png,
        "--mm-per-px",
        "0.03",
        "--json",
        "--timeout-ms",
        "5000",
    ]);
    assert!(local["teeth"].as_u64().unwrap() >= 20, "{local}");
    assert_eq!(comparable(&local), comparable(&remote));

    // Sensor frames: --count of them, each measured.
    let v = json(&[
        "measure",
        "--port",
        &port,
        "--count",
        "2",
        "--mm-per-px",
        "0.03",
        "--json",
        "--timeout-ms",
        "5000",
    ]);
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), 2);
    for o in a {
        assert!((o["pitch_mm"].as_f64().unwrap() - 2.54).abs() < 2e-3, "{o}");
    }
    assert_ne!(a[0]["image"], a[1]["image"], "frame ids differ");
}

/// The text output without the per-image timing (`, 12.3 ms` after the teeth), the
/// one figure that differs between runs.
fn without_ms(text: &str) -> String {
    text.lines()
        .map(|l| match (l.rfind(" teeth, "), l.ends_with(" ms")) {
            (Some(i), true) => &l[..i + " teeth".len()],
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A CSV without its `elapsed_ms` column.
fn without_elapsed(csv: &str) -> Vec<Vec<String>> {
    let rows: Vec<Vec<String>> = csv
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let col = rows[0].iter().position(|h| h == "elapsed_ms").unwrap();
    rows.into_iter()
        .map(|mut r| {
            r.remove(col);
            r
        })
        .collect()
}

/// Two overlay PNGs that may differ only in their legend's timing line ("N TEETH,
/// 12.3 MS"): the same size, and every differing pixel within one text line's rows
/// (9 px x the text scale 2 of these frames' 1100 px side).
fn same_but_the_timing(a: &[u8], b: &[u8], name: &str) {
    let a = image::load_from_memory(a).unwrap().into_rgb8();
    let b = image::load_from_memory(b).unwrap().into_rgb8();
    assert_eq!(a.dimensions(), b.dimensions(), "{name}");
    let rows: Vec<u32> = a
        .enumerate_pixels()
        .filter(|&(x, y, p)| b.get_pixel(x, y) != p)
        .map(|(_, y, _)| y)
        .collect();
    if let (Some(lo), Some(hi)) = (rows.iter().min(), rows.iter().max()) {
        assert!(hi - lo < 18, "{name}: differs on rows {lo}..={hi}");
    }
}

#[test]
fn a_batch_gives_the_same_output_with_any_number_of_jobs() {
    let dir = tmpdir("mcli", "jobs");
    let images = dir.join("images");
    std::fs::create_dir_all(&images).unwrap();
    // Frames of different sizes (so workers finish out of order), one unreadable
    // file, one without a thread.
    for i in 0..5u32 {
        let mut s = scene(None);
        s.thread.phase_mm = 0.4 * f64::from(i);
        s.seed = u64::from(i) + 7;
        s.camera.height = 1100 - 40 * (i % 3);
        frame(&images, &format!("rod{i}.png"), &s);
    }
    std::fs::write(images.join("rod2b.png"), b"not a png").unwrap();
    image::GrayImage::from_pixel(400, 300, image::Luma([128]))
        .save(images.join("blank.png"))
        .unwrap();
    let images = images.to_str().unwrap();

    // (exit code, stdout, stderr, CSV, summary, overlays) of one run.
    let run = |jobs: Option<&str>, json: bool| {
        let out = dir.join(format!("out-{}-{json}", jobs.unwrap_or("default")));
        std::fs::create_dir_all(&out).unwrap();
        let (csv, summary, overlay) = (
            out.join("rows.csv"),
            out.join("summary.json"),
            out.join("ov.png"),
        );
        let mut args = vec![
            "measure",
            images,
            "--mm-per-px",
            "0.03",
            "--standard",
            "api-11b-1-1/16",
            "--csv",
            csv.to_str().unwrap(),
            "--summary-json",
            summary.to_str().unwrap(),
            "--overlay",
            overlay.to_str().unwrap(),
        ];
        if json {
            args.push("--json");
        }
        if let Some(n) = jobs {
            args.extend(["--jobs", n]);
        }
        let (code, stdout, stderr) = threadcam(&args);
        let stdout = if json {
            let v: Value =
                serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
            let a: Vec<Value> = v
                .as_array()
                .unwrap()
                .iter()
                .map(|o| {
                    let mut o = o.clone();
                    o.as_object_mut().unwrap().remove("elapsed_ms");
                    // The overlay's path names the run's output folder.
                    if let Some(p) = o.get_mut("overlay") {
                        let name = Path::new(p.as_str().unwrap()).file_name().unwrap();
                        *p = Value::from(name.to_str().unwrap());
                    }
                    o
                })
                .collect();
            format!("{a:#?}")
        } else {
            without_ms(&stdout.replace(out.to_str().unwrap(), "OUT"))
        };
        let mut overlays: Vec<(String, Vec<u8>)> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.file_name().unwrap().to_str().unwrap().starts_with("ov-"))
            .map(|p| {
                (
                    p.file_name().unwrap().to_str().unwrap().to_string(),
                    std::fs::read(&p).unwrap(),
                )
            })
            .collect();
        overlays.sort();
        (
            code,
            stdout,
            stderr,
            without_elapsed(&std::fs::read_to_string(&csv).unwrap()),
            std::fs::read_to_string(&summary).unwrap(),
            overlays,
        )
    };

    for json in [false, true] {
        let serial = run(Some("1"), json);
        // The unreadable file: bad input, exit 2, the thread-less frame one line
        // before it; four frames measured, in name order.
        assert_eq!(serial.0, Some(2), "{}", serial.2);
        assert_eq!(serial.2.lines().count(), 2, "{}", serial.2);
        assert!(serial.2.contains("blank.png"), "{}", serial.2);
        assert!(serial.2.contains("rod2b.png"), "{}", serial.2);
        assert_eq!(serial.3.len(), 8, "{:?}", serial.3);
        let names: Vec<&str> = serial.3[1..].iter().map(|r| r[0].as_str()).collect();
        assert!(names[0].ends_with("blank.png") && names[4].ends_with("rod2b.png"));
        assert_eq!(serial.5.len(), 5, "one overlay per measured frame");
        for jobs in [Some("2"), Some("3"), Some("16"), None] {
            let par = run(jobs, json);
            assert_eq!(par.0, serial.0, "--jobs {jobs:?}: exit code");
            assert_eq!(par.1, serial.1, "--jobs {jobs:?}: stdout");
            assert_eq!(par.2, serial.2, "--jobs {jobs:?}: stderr");
            assert_eq!(par.3, serial.3, "--jobs {jobs:?}: CSV");
            assert_eq!(par.4, serial.4, "--jobs {jobs:?}: summary");
            assert_eq!(par.5.len(), serial.5.len(), "--jobs {jobs:?}: overlays");
            for ((name, a), (other, b)) in par.5.iter().zip(&serial.5) {
                assert_eq!(name, other, "--jobs {jobs:?}: overlays");
                same_but_the_timing(a, b, name);
            }
        }
    }

    // --jobs 0 is bad input: exit 2, one line.
    let (code, out, err) = threadcam(&["measure", images, "--mm-per-px", "0.03", "--jobs", "0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(out.is_empty(), "{out}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--jobs"), "{err}");
}
