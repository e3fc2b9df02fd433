//! The internal-rig calibration check (issue 7 item 3), shared by
//! `tests/calib_internal.rs` and `examples/calib_internal_sweep.rs`: render the
//! calibration images of `threadcam-sim render-internal-calib` for one seed, run the
//! host's steps (b) and (c) (optionally step (a) too: Zhang on the rendered camera
//! views), and compare with the exact truth.
//!
//! Figures: per plane, the angle between the normals (deg) and the offset error
//! (`d`, mm, after aligning the normals; `d` is the plane's distance from the camera
//! centre, an extrapolation from where the targets were); and the effect on
//! reconstruction, the quantity that matters: the stripe points of a
//! `render-internal` frame of the same rig (its default 2-7/8 in coupling,
//! noise-free truth pixels) reconstructed with the calibrated planes (camera ray ∩
//! laser plane = virtual point, seed Eq. 6; un-mirrored, Eq. 8) against their true
//! 3D points, max and RMS (mm).

use nalgebra::{Matrix3, Vector3};
use std::path::{Path, PathBuf};
use threadcam_hil_sim::internal::InternalScene;
use threadcam_hil_sim::internal::calib::{CalibScene, CalibTruth, PlaneTruth, Steps, render_calib};
use threadcam_host::calib::camera::Intrinsics;
use threadcam_host::calib::detect::TargetSpec;
use threadcam_host::calib::distortion::Distortion;
use threadcam_host::calib::targets::calibrate_views;
use threadcam_host::calib::{DistortionModel, ZhangOptions};
use threadcam_internal::Plane;
use threadcam_internal::calib::{
    CameraModel, Inputs, InternalCalibReport, calibrate_internal, normal_angle_deg,
};

/// The simulator's default targets, as the host's `--laser-target` / `--mirror-target`.
pub const LASER_TARGET: &str = "chessboard:8x6:4";
/// See [`LASER_TARGET`].
pub const MIRROR_TARGET: &str = "dots:7x5:2.5:1.25";
/// See [`LASER_TARGET`].
pub const CAMERA_TARGET: &str = "chessboard:9x6:4";

/// A plane's errors.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct PlaneError {
    /// Angle between the normals, deg.
    pub angle_deg: f64,
    /// Offset error, mm (normals aligned).
    pub d_mm: f64,
}

/// One seed's result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Outcome {
    /// Noise seed.
    pub seed: u64,
    /// Whether the camera came from Zhang on the rendered views (else the truth).
    pub zhang: bool,
    /// Laser plane.
    pub laser: PlaneError,
    /// Mirrors I1, I2 (refined).
    pub mirrors: [PlaneError; 2],
    /// Mirrors I1, I2 (closed form).
    pub mirrors_closed: [PlaneError; 2],
    /// Reconstruction: largest and RMS point error (mm), points.
    pub recon_max_mm: f64,
    /// See `recon_max_mm`.
    pub recon_rms_mm: f64,
    /// See `recon_max_mm`.
    pub recon_points: usize,
    /// The laser fit's RMS (mm).
    pub laser_fit_rms_mm: f64,
}

/// A scratch folder.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "threadcam-calib-internal-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::create_dir_all(&d);
    d
}

/// Renders `steps` of `scene` into `dir`.
pub fn render(scene: &CalibScene, steps: Steps, dir: &Path) -> CalibTruth {
    let set = render_calib(scene, steps).expect("the default calibration scene renders");
    for (n, img) in &set.images {
        img.save(dir.join(n)).expect("scratch folder is writable");
    }
    set.truth
}

/// The exact camera of a truth file.
pub fn true_camera(t: &CalibTruth) -> CameraModel {
    let k = t.camera_k;
    CameraModel {
        k: Intrinsics {
            alpha: k[0][0],
            beta: k[1][1],
            gamma: k[0][1],
            u0: k[0][2],
            v0: k[1][2],
        },
        dist: Distortion::from_array(t.distortion),
    }
}

/// A truth plane in the camera frame.
pub fn plane(p: &PlaneTruth) -> Plane {
    Plane {
        n: p.n_camera,
        d: p.d_camera,
    }
}

/// Errors of `est` against `truth`.
pub fn errors(est: &Plane, truth: &Plane) -> PlaneError {
    let s = est.normal().dot(&truth.normal()).signum();
    PlaneError {
        angle_deg: normal_angle_deg(est, truth),
        d_mm: s * est.d - truth.d,
    }
}

/// The real point of pixel `px` seen through a face with mirror plane `mirror`: the
/// camera ray meets the laser plane in the virtual point (seed Eq. 6), un-mirrored
/// (Eq. 8).
pub fn reconstruct(
    cam: &CameraModel,
    laser: &Plane,
    mirror: &Plane,
    px: [f64; 2],
) -> Option<Vector3<f64>> {
    let ray = cam.ray(px[0], px[1])?;
    let s = laser.ray_parameter(&ray)?;
    Some(mirror.reflect_point(&(ray * s)))
}

/// Largest and RMS reconstruction error (mm) over the visible stripe points of the
/// default `render-internal` frame (module doc), and their number. The pixels are
/// mapped with `cam`.
pub fn reconstruction_error(
    cam: &CameraModel,
    laser: &Plane,
    mirrors: &[Plane; 2],
) -> (f64, f64, usize) {
    let scene = InternalScene {
        noise: 0.0,
        speckle: 0.0,
        stray: 0.0,
        ..Default::default()
    };
    let (_, it) = threadcam_hil_sim::internal::render_internal(&scene)
        .expect("the default internal scene renders");
    let r = Matrix3::from_fn(|i, j| it.rig.camera_r[i][j]);
    let t = Vector3::from(it.rig.camera_t);
    let (mut max, mut sq, mut n) = (0.0f64, 0.0, 0usize);
    for (side, mirror) in it.sides.iter().zip(mirrors) {
        for p in side.points.iter().filter(|p| p.visible) {
            let truth = r * Vector3::from(p.real_mm) + t;
            let e =
                reconstruct(cam, laser, mirror, p.px).map_or(f64::INFINITY, |q| (q - truth).norm());
            max = max.max(e);
            sq += e * e;
            n += 1;
        }
    }
    (max, (sq / n.max(1) as f64).sqrt(), n)
}

/// Zhang's calibration (full distortion) on the camera-step views in `dir`.
pub fn zhang_camera(t: &CalibTruth, dir: &Path) -> CameraModel {
    let spec: TargetSpec = CAMERA_TARGET.parse().expect("valid spec");
    let views: Vec<Vec<(f64, f64)>> = t
        .camera_step
        .views
        .iter()
        .map(|v| {
            threadcam_host::calib::detect::detect_file(&dir.join(&v.image), &spec)
                .expect("camera-step target found")
                .points
        })
        .collect();
    let opts = ZhangOptions {
        distortion: DistortionModel::Full,
        ..ZhangOptions::default()
    };
    let (rep, _) = calibrate_views(&spec, &views, &opts).expect("Zhang converges");
    CameraModel {
        k: rep.intrinsics,
        dist: rep.distortion,
    }
}

/// Runs steps (b)-(c) (and (a) when `zhang`) for `seed` and compares with the truth.
pub fn run_seed(seed: u64, zhang: bool) -> (Outcome, InternalCalibReport) {
    let dir = scratch(&format!("seed{seed}-{zhang}"));
    let scene = CalibScene {
        seed,
        ..CalibScene::default()
    };
    let steps = Steps {
        camera: zhang,
        laser: true,
        mirror: true,
    };
    let t = render(&scene, steps, &dir);
    let cam = if zhang {
        zhang_camera(&t, &dir)
    } else {
        true_camera(&t)
    };
    let inputs = Inputs {
        laser: t
            .laser_views
            .iter()
            .map(|v| (dir.join(&v.board_image), dir.join(&v.stripe_image)))
            .collect(),
        laser_target: LASER_TARGET.parse().expect("valid spec"),
        mirror: t.mirror_views.iter().map(|v| dir.join(&v.image)).collect(),
        mirror_target: MIRROR_TARGET.parse().expect("valid spec"),
        refine: true,
    };
    let rep = calibrate_internal(&cam, &inputs).expect("the default images calibrate");
    let _ = std::fs::remove_dir_all(&dir);
    let tl = plane(&t.laser_plane);
    let tm = [plane(&t.mirrors[0].plane), plane(&t.mirrors[1].plane)];
    let mirrors = [rep.mirrors[0].plane, rep.mirrors[1].plane];
    let (recon_max_mm, recon_rms_mm, recon_points) =
        reconstruction_error(&cam, &rep.laser.plane, &mirrors);
    let out = Outcome {
        seed,
        zhang,
        laser: errors(&rep.laser.plane, &tl),
        mirrors: [errors(&mirrors[0], &tm[0]), errors(&mirrors[1], &tm[1])],
        mirrors_closed: [
            errors(&rep.mirrors[0].closed_form, &tm[0]),
            errors(&rep.mirrors[1].closed_form, &tm[1]),
        ],
        recon_max_mm,
        recon_rms_mm,
        recon_points,
        laser_fit_rms_mm: rep.laser.rms_mm,
    };
    (out, rep)
}

/// One line per outcome.
pub fn line(o: &Outcome) -> String {
    format!(
        "seed {:2} {}: laser {:.5} deg {:+.2} um; I1 {:.5} deg {:+.2} um; I2 {:.5} deg {:+.2} um (closed form I1 {:.5} deg {:+.2} um, I2 {:.5} deg {:+.2} um); reconstruction max {:.2} um RMS {:.2} um ({} points)",
        o.seed,
        if o.zhang { "zhang" } else { "exact" },
        o.laser.angle_deg,
        o.laser.d_mm * 1e3,
        o.mirrors[0].angle_deg,
        o.mirrors[0].d_mm * 1e3,
        o.mirrors[1].angle_deg,
        o.mirrors[1].d_mm * 1e3,
        o.mirrors_closed[0].angle_deg,
        o.mirrors_closed[0].d_mm * 1e3,
        o.mirrors_closed[1].angle_deg,
        o.mirrors_closed[1].d_mm * 1e3,
        o.recon_max_mm * 1e3,
        o.recon_rms_mm * 1e3,
        o.recon_points
    )
}

/// The blur step's outcome on one rendered laser step (issue 19 item 3).
#[derive(Clone, Debug, serde::Serialize)]
pub struct BlurOutcome {
    /// The renderer's PSF sigma (px) and sheet sigma (mm).
    pub true_psf_px: f64,
    /// See `true_psf_px`.
    pub true_sheet_mm: f64,
    /// The fit.
    pub fit: threadcam_internal::calib::psf::BlurFit,
    /// Per image: the truth's mean closed-form width (px, rms over the truth
    /// samples), the mean width measured (px, rms), Steger's `stripe_sigma_px`, the
    /// truth's rms `|a . n|` and the host's `g` (px/mm).
    pub images: Vec<[f64; 5]>,
}

/// Renders the laser step of `scene` (its stripe model, `imaging.blur_px`,
/// `rig.sheet_mm`) into a scratch folder, fits the laser plane with the exact camera
/// and runs the blur step.
pub fn run_blur(scene: &CalibScene, name: &str) -> BlurOutcome {
    let dir = scratch(name);
    let steps = Steps {
        camera: false,
        laser: true,
        mirror: false,
    };
    let t = render(scene, steps, &dir);
    let cam = true_camera(&t);
    let pairs: Vec<(PathBuf, PathBuf)> = t
        .laser_views
        .iter()
        .map(|v| (dir.join(&v.board_image), dir.join(&v.stripe_image)))
        .collect();
    let spec: TargetSpec = LASER_TARGET.parse().expect("valid spec");
    let laser = threadcam_internal::calib::fit_laser_plane(&cam, &pairs, &spec)
        .expect("the laser step calibrates");
    let (fit, pts) = threadcam_internal::calib::psf::calibrate_blur(&cam, &laser)
        .expect("the laser images are readable");
    let mut images = Vec::new();
    for (v, p) in t.laser_views.iter().zip(&pts) {
        let rms = |it: &mut dyn Iterator<Item = f64>| {
            let (s, n) = it.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
            (s / n.max(1) as f64).sqrt()
        };
        let truth_w = rms(&mut v.stripe.iter().map(|s| s.width_px));
        let truth_g = rms(&mut v.stripe.iter().map(|s| {
            (s.sheet_px_per_mm[0] * s.normal[0] + s.sheet_px_per_mm[1] * s.normal[1]).abs()
        }));
        let (got_w, got_g) = p.as_ref().map_or((f64::NAN, f64::NAN), |p| {
            (
                rms(&mut p.iter().map(|q| q.width_px)),
                rms(&mut p.iter().map(|q| q.g_px_per_mm)),
            )
        });
        let img = image::open(dir.join(&v.stripe_image))
            .expect("rendered")
            .to_luma8();
        let steger = threadcam_internal::steger::extract(
            &img,
            &threadcam_internal::StegerOptions::default(),
        )
        .map_or(f64::NAN, |e| e.stripe_sigma_px);
        images.push([truth_w, got_w, steger, truth_g, got_g]);
    }
    let _ = std::fs::remove_dir_all(&dir);
    BlurOutcome {
        true_psf_px: scene.imaging.blur_px,
        true_sheet_mm: scene.rig.sheet_mm,
        fit,
        images,
    }
}

/// One line per blur outcome.
pub fn blur_line(o: &BlurOutcome) -> String {
    let f = &o.fit;
    let mut s = format!(
        "truth psf {:.3} px sheet {:.4} mm: fit psf {:.4} +- {:.4} px, sheet {:.5} +- {:.5} mm, determined {}{}; chi2/dof {:?}",
        o.true_psf_px,
        o.true_sheet_mm,
        f.psf_sigma_px,
        f.psf_sigma_sd_px,
        f.sheet_mm,
        f.sheet_sd_mm,
        f.determined,
        f.reason
            .as_ref()
            .map_or(String::new(), |r| format!(" ({r})")),
        f.chi2_per_dof
    );
    for i in &o.images {
        s += &format!(
            "\n  width truth {:.4} measured {:.4} ({:+.2} %), Steger {:.4} ({:+.1} %); g truth {:.3} host {:.3} px/mm",
            i[0],
            i[1],
            100.0 * (i[1] / i[0] - 1.0),
            i[2],
            100.0 * (i[2] / i[0] - 1.0),
            i[3],
            i[4]
        );
    }
    s
}
