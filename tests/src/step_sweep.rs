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
//!
//! A block over several frames ([`run_block`], `measure-step --combine`): block `i`'s
//! scene with the block slid along the face between frames (±2 mm about its place)
//! and a new noise seed per frame, which gives the new speckle that a new patch of
//! surface under the laser would (the renderer's speckle is keyed by the seed, not by
//! the surface); its pose and the image conditions otherwise those of frame `i`.

use crate::stats::Mix;
use serde::Serialize;
use threadcam_hil_sim::internal::calib::MirrorName;
use threadcam_hil_sim::internal::step_block::{StepScene, StepTruth, render_step};
use threadcam_internal::step::{
    StepCombined, StepMeasurement, StepOptions, StepRun, combine_steps, measure_step,
};
use threadcam_internal::{Extractor, InternalRig, Reconstructor, StegerOptions};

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
        psf_sigma_px: None,
        sheet_mm: None,
    }
}

/// Frame `k` of `n` of block `i` slid along the face (module doc), without speckle if
/// `speckle_off`.
pub fn block_scene(i: u32, k: u32, n: u32, speckle_off: bool) -> StepScene {
    let mut s = frame_scene(i);
    s.rig.seed = (u64::from(i) << 20) + u64::from(k) + 50_000;
    let t = if n > 1 {
        f64::from(k) / f64::from(n - 1)
    } else {
        0.5
    };
    s.placement.along_mm += 4.0 * t - 2.0;
    if speckle_off {
        s.rig.speckle = 0.0;
    }
    s
}

/// One block's combination: errors of the combined figures against the truth (um).
#[derive(Clone, Debug, Serialize)]
pub struct BlockResult {
    /// Block index.
    pub block: u32,
    /// Frames rendered.
    pub frames: u32,
    /// Frames measured.
    pub measured: usize,
    /// Frames the combination used.
    pub used: usize,
    /// The seed's figure, combined.
    pub step_height_um: Option<f64>,
    /// Its standard error (um).
    pub step_height_se_um: Option<f64>,
    /// The parallel fit, combined.
    pub plane_distance_um: Option<f64>,
    /// Its standard error (um).
    pub plane_distance_se_um: Option<f64>,
    /// One frame's sd of the two figures (um).
    pub frame_sd_um: (f64, f64),
    /// The frames' fits' root-mean-square standard errors, one frame (um): what
    /// `frame_sd_um` should be if the fits judge their noise right.
    pub frame_fit_se_um: (f64, f64),
    /// Whether the combination took the frames for independent views.
    pub independent: bool,
}

/// Renders `n` frames of block `i` slid along the face, measures each with `rig` (the
/// truth's if `None`) and the device extractor (or Steger), and combines them as
/// `measure-step --combine` does.
pub fn run_block(
    i: u32,
    n: u32,
    speckle_off: bool,
    steger: bool,
    rig: Option<&InternalRig>,
) -> BlockResult {
    let ex = extractor(steger);
    let results = crate::parallel::map_frames(n, |k| {
        let (img, truth) =
            render_step(&block_scene(i, k, n, speckle_off)).expect("sweep frames render");
        let rig = rig.cloned().unwrap_or_else(|| truth_rig(&truth));
        let rec = Reconstructor::new(&rig).expect("rig");
        let m = measure_step(&img, &rec, &ex, &StepOptions::default())
            .ok()
            .map(|r| r.measurement);
        (m, truth.line_distance_mm)
    });
    // Sliding along the face leaves the block's pose, so every frame's truth is the
    // same; the first frame's is the block's.
    let want = results.first().map_or(f64::NAN, |r| r.1);
    assert!(
        results.iter().all(|r| (r.1 - want).abs() < 1e-9),
        "block {i}: sliding changed the truth"
    );
    let measured: Vec<&StepMeasurement> = results.iter().filter_map(|r| r.0.as_ref()).collect();
    let um = |v: f64| Some(v * 1e3);
    let mut out = BlockResult {
        block: i,
        frames: n,
        measured: measured.len(),
        used: 0,
        step_height_um: None,
        step_height_se_um: None,
        plane_distance_um: None,
        plane_distance_se_um: None,
        frame_sd_um: (f64::NAN, f64::NAN),
        frame_fit_se_um: (f64::NAN, f64::NAN),
        independent: false,
    };
    if let Ok(StepCombined {
        step_height_mm,
        step_height_se_mm,
        plane_distance_mm,
        plane_distance_se_mm,
        frame_sd,
        predicted_se,
        used,
        independent,
        ..
    }) = combine_steps(&measured)
    {
        out.independent = independent;
        let root_n = (used.len() as f64).sqrt();
        out.used = used.len();
        out.step_height_um = um(step_height_mm - want);
        out.step_height_se_um = um(step_height_se_mm);
        out.plane_distance_um = um(plane_distance_mm - want);
        out.plane_distance_se_um = um(plane_distance_se_mm);
        out.frame_sd_um = (
            frame_sd.step_height_mm * 1e3,
            frame_sd.plane_distance_mm * 1e3,
        );
        out.frame_fit_se_um = (
            predicted_se.step_height_mm * root_n * 1e3,
            predicted_se.plane_distance_mm * root_n * 1e3,
        );
    }
    out
}
