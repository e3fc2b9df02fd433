//! The step-block check of issue 7 (seed 001 sec. 5.2, Fig. 11; "reconstruction of the
//! seed's 10 mm step block to 2 um"): varied `render-internal-step` frames measured by
//! the host's `internal::step` against the renderer's exact truth.
//!
//! ```text
//! frame_scene(i) ─► render_step ─► measure_step (device or Steger ─► Eq. 4-9 ─► lines)
//!   ─► FrameResult: errors of step_height_mm, plane_distance_mm, mirror_parallel_mm (um)
//! ```
//!
//! Frame `i` is a pure function of `i` (seeded): noise seed; additive noise 1-4 grey
//! levels, speckle 0.1-0.3, stripe sigma 1.0-1.5 px, blur 0.6-1.0 px, mirror ghost
//! 0-0.12 (the ranges of [`crate::internal_sweep`]); the block's pose: standoff 28-32
//! mm, along the face 28-32 mm, across -5..5 mm, tilt -3..3 deg (normals in the laser
//! plane), yaw -10..10 deg; every fourth frame in front of face I2. Frame 0 is the
//! default scene. The truth of the in-plane measure is the truth's `line_distance_mm`
//! (= 10 mm without roll).

use crate::stats::Mix;
use serde::Serialize;
use threadcam_hil_sim::internal::calib::MirrorName;
use threadcam_hil_sim::internal::step_block::{StepScene, StepTruth, render_step};
use threadcam_host::internal::step::{StepOptions, StepRun, measure_step};
use threadcam_host::internal::{Extractor, InternalRig, Reconstructor, StegerOptions};

/// The scene of frame `i` (module doc).
pub fn frame_scene(i: u32) -> StepScene {
    let mut s = StepScene::default();
    if i == 0 {
        return s;
    }
    let mut r = Mix(0x7374_6570_0000_0000 ^ u64::from(i));
    s.rig.seed = u64::from(i) + 9000;
    s.rig.noise = r.range(1.0, 4.0);
    s.rig.speckle = r.range(0.1, 0.3);
    s.rig.stripe_width_px = r.range(1.0, 1.5);
    s.rig.blur_px = r.range(0.6, 1.0);
    s.rig.stray = r.range(0.0, 0.12);
    let p = &mut s.placement;
    p.standoff_mm = r.range(28.0, 32.0);
    p.along_mm = r.range(28.0, 32.0);
    p.across_mm = r.range(-5.0, 5.0);
    p.tilt_deg = r.range(-3.0, 3.0);
    p.yaw_deg = r.range(-10.0, 10.0);
    if i % 4 == 3 {
        p.face = MirrorName::I2;
    }
    s
}

/// The exact rig of a truth.
pub fn truth_rig(t: &StepTruth) -> InternalRig {
    let text = serde_json::to_string(t).expect("truth serialises");
    InternalRig::from_truth_json_str(&text).expect("the truth rig is valid")
}

/// The device extractor (the default of `threadcam measure-step`) or Steger.
pub fn extractor(steger: bool) -> Extractor {
    if steger {
        Extractor::Steger(StegerOptions::default())
    } else {
        Extractor::Device(threadcam_protocol::config::StripeParams::default())
    }
}

/// One frame's result (errors = measured - truth, um).
#[derive(Clone, Debug, Serialize)]
pub struct FrameResult {
    /// Frame index.
    pub frame: u32,
    /// The seed's figure, mean distance of the middle points from the lower line.
    pub step_height_um: Option<f64>,
    /// Its standard uncertainty (um).
    pub step_height_se_um: Option<f64>,
    /// Common-direction (parallel) fit.
    pub plane_distance_um: Option<f64>,
    /// Its standard uncertainty (um).
    pub plane_distance_se_um: Option<f64>,
    /// Face-normal route.
    pub mirror_parallel_um: Option<f64>,
    /// Points on the lower / middle step.
    pub points: (usize, usize),
    /// Why the frame gave nothing.
    pub failure: Option<String>,
}

/// Renders frame `i` and measures it with the rig `rig` (the truth's if `None`);
/// `speckle_off` renders it without the speckle (the dominant error, BENCHMARKS.md).
pub fn run_frame(
    i: u32,
    speckle_off: bool,
    steger: bool,
    rig: Option<&InternalRig>,
) -> (FrameResult, Option<StepRun>) {
    let mut scene = frame_scene(i);
    if speckle_off {
        scene.rig.speckle = 0.0;
    }
    let (img, truth) = render_step(&scene).expect("sweep frames render");
    let rig = rig.cloned().unwrap_or_else(|| truth_rig(&truth));
    let rec = Reconstructor::new(&rig).expect("rig");
    let want = truth.line_distance_mm;
    match measure_step(&img, &rec, &extractor(steger), &StepOptions::default()) {
        Ok(run) => {
            let m = &run.measurement;
            let um = |v: f64| Some((v - want) * 1e3);
            (
                FrameResult {
                    frame: i,
                    step_height_um: um(m.step_height_mm),
                    step_height_se_um: Some(m.step_height_se_mm * 1e3),
                    plane_distance_um: um(m.plane_distance_mm),
                    plane_distance_se_um: Some(m.plane_distance_se_mm * 1e3),
                    mirror_parallel_um: um(m.mirror_parallel_mm),
                    points: (m.steps[0].points, m.steps[1].points),
                    failure: None,
                },
                Some(run),
            )
        }
        Err(e) => (
            FrameResult {
                frame: i,
                step_height_um: None,
                step_height_se_um: None,
                plane_distance_um: None,
                plane_distance_se_um: None,
                mirror_parallel_um: None,
                points: (0, 0),
                failure: Some(e.to_string()),
            },
            None,
        ),
    }
}

/// A rig calibrated the way `threadcam calibrate-internal` does it, on the
/// `render-internal-calib` images of noise seed `seed` (steps b-c; the camera exact,
/// step a not run): the sweep frames share that rig's camera, laser and prism.
pub fn calibrated_rig(seed: u64) -> InternalRig {
    let (_, rep) = crate::calib_internal::run_seed(seed, false);
    let (_, truth) = render_step(&StepScene::default()).expect("frame 0 renders");
    let k = truth.rig.camera_k;
    InternalRig {
        camera: threadcam_host::calib::camera::Intrinsics {
            alpha: k[0][0],
            beta: k[1][1],
            gamma: k[0][1],
            u0: k[0][2],
            v0: k[1][2],
        },
        distortion: threadcam_host::calib::distortion::Distortion::from_array(
            truth.rig.camera_distortion,
        ),
        image_size: Some((truth.image_width, truth.image_height)),
        laser_plane: rep.laser.plane,
        mirrors: [rep.mirrors[0].plane, rep.mirrors[1].plane],
        ghost: None,
    }
}
