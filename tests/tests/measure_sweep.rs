//! The accuracy sweep (issues 4 and 17), reduced for `cargo test`: eight of the sweep's
//! frames (`threadcam_tests::sweep`, the same scenes: real helical threads, the seed's
//! rod and ISO M8-M36, telecentric views tilted up to 3 deg and pinhole cameras
//! 150-800 mm away tilted up to 2 deg, axis horizontal and vertical, blur 0.8-1.5 px,
//! noise 1-4 grey levels, dust, filings, oil films and background particles) on a
//! 2740 x 1824 sensor, i.e. a quarter of the seed's frame area (scales too fine to
//! show the whole thread on it are raised). Frames 2, 3, 6, 7 and 26 are pinhole
//! views, 0, 13 and 21 telecentric; 21 is the hardest (M12 at 0.029 mm/px, 60 px per
//! pitch), 7 and 26 have few teeth.
//!
//! Asserts the issue's targets on the 95th percentile |error| (nearest rank over the
//! eight frames, i.e. the largest) against the axial-section truth: pitch <= 0.25 um,
//! major, minor and pitch diameter <= 2 um, included angle <= 0.03 deg, every
//! parameter of every frame measured. The full sweep (36 frames at 5480 x 3648) is `cargo
//! run --release -p threadcam-tests --example measure_sweep -- 36`; its figures are in
//! BENCHMARKS.md. Figures are printed (`cargo test --test measure_sweep --
//! --nocapture`).

use threadcam_tests::sweep::{Sensor, run_frame, summarise, targets};

/// A quarter of the seed sensor's area.
const REDUCED: Sensor = Sensor {
    width: 2740,
    height: 1824,
};

/// The frames (module doc).
const FRAMES: [u32; 8] = [0, 2, 3, 6, 7, 13, 21, 26];

#[test]
fn reduced_sweep_meets_the_issue_4_targets() {
    let frames: Vec<_> = FRAMES
        .iter()
        .map(|&i| {
            let f = run_frame(i, REDUCED);
            eprintln!("{f:?}");
            f
        })
        .collect();
    let s = summarise(&frames);
    eprint!("{}", s.table());
    assert_eq!(s.failed, 0, "failed frames: {frames:#?}");
    assert_eq!(s.pitch_um.n, FRAMES.len());
    assert!(
        s.pitch_um.p95 <= targets::PITCH_UM,
        "pitch p95 {} um",
        s.pitch_um.p95
    );
    for (name, st) in [
        ("major", &s.major_um),
        ("minor", &s.minor_um),
        ("pitch diameter", &s.pitch_diameter_um),
    ] {
        assert!(
            st.p95 <= targets::DIAMETER_UM,
            "{name} diameter p95 {} um",
            st.p95
        );
    }
    // The included angle meets its target on every frame, frame 21's short flanks
    // (M12, 1.75 mm pitch at 0.029 mm/px: 60 px per pitch, a vertical axis) too: it
    // read -0.057 deg while the flank end trim took a shallow flank's points in row
    // order (`teeth::FLANK_REVERSED_MASK`), -0.154 without the trim.
    assert!(
        s.angle_deg.p95 <= targets::ANGLE_DEG,
        "included angle p95 {} deg",
        s.angle_deg.p95
    );
}
