//! The calibrated internal-thread rig (seed 001 sec. 3.1, 4.2): camera intrinsics and
//! distortion, the laser plane and the two mirror planes, all in the camera frame
//! (`X_c = R X_w + t`, mm, z along the optical axis).
//!
//! A plane is `n . X = d` with `|n| = 1`. A mirror in plane `(n, d)` maps a point to
//! its image `X' = X - 2 (n . X - d) n`, i.e. the homogeneous matrix
//! `[I - 2 n n^T, 2 d n]` of seed Eq. 8 (an involution: the same map un-mirrors).
//!
//! In the calibration JSON (the camera calibration file of issue 4/5 with two more
//! keys; other keys are kept):
//!
//! ```json
//! {
//!   "camera_matrix": [9 numbers], "distortion": [k1, k2, p1, p2, k3],
//!   "laser_plane": {"n": [3 numbers], "d": mm},
//!   "mirrors": [{"name": "I1", "n": [..3], "d": mm}, {"name": "I2", "n": [..3], "d": mm}],
//!   "ghost": {"offset_mm": mm, "peak": grey, "sigma_px": px, "background": grey,
//!             "stripe_sigma_px": px},           (optional: calibrate-internal --ghost)
//!   "psf_sigma_px": px,                         (optional: calibrate-internal step b;
//!                                                absent: no blur correction)
//!   "sheet_mm": mm                              (optional: the laser sheet's sigma;
//!                                                absent: a thin sheet)
//! }
//! ```

use super::blur::check_sigma;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use threadcam_host::calib::camera::Intrinsics;
use threadcam_host::calib::distortion::Distortion;
use threadcam_host::calib::io::intrinsics_from_matrix;
use threadcam_host::stats::median;

/// Half-range (mm) of the scan for the ghost plane's offset from the face: a prism's
/// glass is thinner than this.
pub const GHOST_SCAN_MM: f64 = 4.0;

/// The ghost as a property of the rig (the prism's front surface), stored with the
/// calibration (`"ghost"` in the rig file) so that points without an image, the
/// device's column centroids, can be corrected for it ([`super::device_ghost`]; estimated by [`super::ghost`]). Grey
/// levels are those of the frames it was estimated on: the same exposure and laser
/// power.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GhostModel {
    /// Offset of the ghost's plane from the prism face along its normal (towards the
    /// camera positive), mm.
    pub offset_mm: f64,
    /// The ghost's peak above the background, grey levels.
    pub peak: f64,
    /// The ghost's Gaussian sigma across its centre line, px.
    pub sigma_px: f64,
    /// The background grey level.
    pub background: f64,
    /// The stripe's own Gaussian sigma across its centre line, px.
    pub stripe_sigma_px: f64,
}

impl GhostModel {
    /// The per-value median of several estimates (each frame's speckle and noise
    /// differ; one odd frame does not move it); `None` for none.
    pub fn median_of(models: &[GhostModel]) -> Option<GhostModel> {
        if models.is_empty() {
            return None;
        }
        let m = |f: fn(&GhostModel) -> f64| {
            let mut v: Vec<f64> = models.iter().map(f).collect();
            median(&mut v)
        };
        Some(GhostModel {
            offset_mm: m(|g| g.offset_mm),
            peak: m(|g| g.peak),
            sigma_px: m(|g| g.sigma_px),
            background: m(|g| g.background),
            stripe_sigma_px: m(|g| g.stripe_sigma_px),
        })
    }

    /// `None` when every value is usable: finite, the offset within
    /// [`GHOST_SCAN_MM`], the peak and background within 0-255 grey levels, the
    /// sigmas within 0.1-20 px; else what is wrong.
    pub fn problem(&self) -> Option<&'static str> {
        let finite = [
            self.offset_mm,
            self.peak,
            self.sigma_px,
            self.background,
            self.stripe_sigma_px,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite {
            Some("every value must be a finite number")
        } else if self.offset_mm.abs() > GHOST_SCAN_MM {
            Some("offset_mm must be within +-4 mm")
        } else if !(0.0..=255.0).contains(&self.peak) || !(0.0..=255.0).contains(&self.background) {
            Some("peak and background must be grey levels, 0-255")
        } else if !(0.1..=20.0).contains(&self.sigma_px)
            || !(0.1..=20.0).contains(&self.stripe_sigma_px)
        {
            Some("sigma_px and stripe_sigma_px must be within 0.1-20 px")
        } else {
            None
        }
    }
}

/// A plane `n . X = d`, `|n| = 1`, camera frame, mm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal.
    pub n: [f64; 3],
    /// Signed distance of the plane from the camera centre along `n`, mm.
    pub d: f64,
}

impl Plane {
    /// A plane from any non-zero normal and a point on it.
    pub fn through(normal: Vector3<f64>, point: Vector3<f64>) -> Option<Plane> {
        let len = normal.norm();
        if !(len.is_finite() && len > 0.0) {
            return None;
        }
        let n = normal / len;
        Some(Plane {
            n: [n.x, n.y, n.z],
            d: n.dot(&point),
        })
    }

    /// The unit normal as a vector.
    pub fn normal(&self) -> Vector3<f64> {
        Vector3::from(self.n)
    }

    /// Signed distance of `p` from the plane (along `n`), mm.
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal().dot(p) - self.d
    }

    /// Mirror image of a point in this plane (seed Eq. 8).
    pub fn reflect_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        p - 2.0 * self.distance(p) * self.normal()
    }

    /// Mirror image of another plane in this plane.
    pub fn reflect_plane(&self, other: &Plane) -> Plane {
        let n = self.normal();
        let m = other.normal();
        let m2 = m - 2.0 * n.dot(&m) * n;
        // A point on `other`, mirrored, lies on the image plane.
        let p = self.reflect_point(&(m * other.d));
        Plane {
            n: [m2.x, m2.y, m2.z],
            d: m2.dot(&p),
        }
    }

    /// Where the ray `s * dir` (from the camera centre, `s > 0`) meets the plane, as `s`;
    /// `None` if parallel or behind the camera.
    pub fn ray_parameter(&self, dir: &Vector3<f64>) -> Option<f64> {
        let den = self.normal().dot(dir);
        if den.abs() < 1e-12 {
            return None;
        }
        let s = self.d / den;
        (s.is_finite() && s > 0.0).then_some(s)
    }

    /// This plane, given in a world frame, in the camera frame `X_c = R X_w + t`.
    pub fn to_camera(&self, r: &Matrix3<f64>, t: &Vector3<f64>) -> Plane {
        let n = r * self.normal();
        Plane {
            n: [n.x, n.y, n.z],
            d: self.d + n.dot(t),
        }
    }

    fn check(&self, what: &'static str) -> Result<(), RigError> {
        let len = self.normal().norm();
        if !(self.d.is_finite() && len.is_finite() && (len - 1.0).abs() < 1e-6) {
            return Err(RigError::BadPlane(what));
        }
        Ok(())
    }
}

/// The calibrated rig: camera, laser plane, mirrors `[I1, I2]`.
#[derive(Clone, Debug, PartialEq)]
pub struct InternalRig {
    /// Camera intrinsics.
    pub camera: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
    /// Image size (width, height), px, when known.
    pub image_size: Option<(u32, u32)>,
    /// The plane of the emitted laser fan (seed 4.2 b calibrates it with the prism
    /// out), camera frame. The virtual stripe points the camera sees lie in it; the
    /// real ones in its mirror image in each face.
    pub laser_plane: Plane,
    /// Mirrors I1 and I2, camera frame.
    pub mirrors: [Plane; 2],
    /// The mirror's ghost (the prism's front surface), when estimated
    /// (`calibrate-internal --ghost`): the device's centroids are corrected for it.
    pub ghost: Option<GhostModel>,
    /// The lens PSF's Gaussian sigma (px) at the stripe, when calibrated
    /// (`calibrate-internal` step b, key `psf_sigma_px`): the stripe centres are
    /// corrected for the blur's curvature shift ([`super::blur`]). A rig file without
    /// the key (written before issue 19) has `None`: no correction, the centres as
    /// extracted.
    pub psf_sigma_px: Option<f64>,
    /// The laser sheet's thickness, Gaussian sigma (mm), when known (key `sheet_mm`):
    /// the blur correction's sheet term. `None` (a file without the key): a thin
    /// sheet.
    pub sheet_mm: Option<f64>,
}

/// Why a rig calibration file was rejected (bad input: exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// Not JSON.
    #[error("rig calibration is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A key is absent.
    #[error("rig calibration: missing key `{0}` (run `threadcam calibrate-internal` first)")]
    MissingKey(&'static str),
    /// The camera part is invalid.
    #[error("rig calibration: {0}")]
    Camera(#[from] threadcam_host::calib::io::CalibFileError),
    /// A plane is not a unit normal plus a finite distance.
    #[error("rig calibration: `{0}` must be {{\"n\": [3 numbers, unit length], \"d\": number}}")]
    BadPlane(&'static str),
    /// The ghost model is malformed or out of range.
    #[error(
        "rig calibration: `ghost` must be {{\"offset_mm\", \"peak\", \"sigma_px\", \"background\", \"stripe_sigma_px\"}}: {0}"
    )]
    BadGhost(&'static str),
    /// The PSF sigma is not a number within range.
    #[error("rig calibration: `psf_sigma_px` must be a number of px within 0..=4 (got {0})")]
    BadPsf(f64),
    /// The sheet thickness is not a number of mm within range.
    #[error("rig calibration: `sheet_mm` must be a number of mm within 0..=1 (got {0})")]
    BadSheet(String),
}

#[derive(Serialize, Deserialize)]
struct MirrorRecord {
    name: String,
    n: [f64; 3],
    d: f64,
}

impl InternalRig {
    /// Parses and checks the rig keys of a calibration file's text.
    pub fn from_json_str(text: &str) -> Result<Self, RigError> {
        let v: Value = serde_json::from_str(text)?;
        let obj = v.as_object().ok_or(RigError::MissingKey("camera_matrix"))?;
        let k: Vec<f64> = obj
            .get("camera_matrix")
            .map(|k| serde_json::from_value(k.clone()))
            .transpose()
            .map_err(|_| {
                RigError::Camera(threadcam_host::calib::io::CalibFileError::WrongType {
                    key: "camera_matrix",
                    expected: "an array of 9 numbers",
                })
            })?
            .ok_or(RigError::MissingKey("camera_matrix"))?;
        let camera = intrinsics_from_matrix(&k)?;
        let distortion = match obj.get("distortion").filter(|d| !d.is_null()) {
            None => Distortion::default(),
            Some(d) => {
                let a: [f64; 5] = serde_json::from_value(d.clone()).map_err(|_| {
                    RigError::Camera(threadcam_host::calib::io::CalibFileError::WrongType {
                        key: "distortion",
                        expected: "an array of 5 numbers",
                    })
                })?;
                Distortion::from_array(a)
            }
        };
        let image_size = obj
            .get("image_size")
            .and_then(|s| serde_json::from_value::<[u32; 2]>(s.clone()).ok())
            .map(|[w, h]| (w, h));
        let laser_plane: Plane = serde_json::from_value(
            obj.get("laser_plane")
                .cloned()
                .ok_or(RigError::MissingKey("laser_plane"))?,
        )
        .map_err(|_| RigError::BadPlane("laser_plane"))?;
        laser_plane.check("laser_plane")?;
        let mirrors: Vec<MirrorRecord> = serde_json::from_value(
            obj.get("mirrors")
                .cloned()
                .ok_or(RigError::MissingKey("mirrors"))?,
        )
        .map_err(|_| RigError::BadPlane("mirrors"))?;
        let [m1, m2] =
            <[MirrorRecord; 2]>::try_from(mirrors).map_err(|_| RigError::BadPlane("mirrors"))?;
        let mirrors = [Plane { n: m1.n, d: m1.d }, Plane { n: m2.n, d: m2.d }];
        for m in &mirrors {
            m.check("mirrors")?;
        }
        let ghost = match obj.get("ghost").filter(|g| !g.is_null()) {
            None => None,
            Some(g) => {
                let g: GhostModel = serde_json::from_value(g.clone())
                    .map_err(|_| RigError::BadGhost("five numbers"))?;
                if let Some(why) = g.problem() {
                    return Err(RigError::BadGhost(why));
                }
                Some(g)
            }
        };
        let psf_sigma_px = match obj.get("psf_sigma_px").filter(|g| !g.is_null()) {
            None => None,
            Some(v) => Some(
                v.as_f64()
                    .ok_or(RigError::BadPsf(f64::NAN))
                    .and_then(|s| check_sigma(s).map_err(|_| RigError::BadPsf(s)))?,
            ),
        };
        let sheet_mm = match obj.get("sheet_mm").filter(|g| !g.is_null()) {
            None => None,
            Some(v) => match v.as_f64() {
                Some(s) if s.is_finite() && (0.0..=1.0).contains(&s) => Some(s),
                _ => return Err(RigError::BadSheet(v.to_string())),
            },
        };
        Ok(InternalRig {
            camera,
            distortion,
            image_size,
            laser_plane,
            mirrors,
            ghost,
            psf_sigma_px,
            sheet_mm,
        })
    }

    /// The exact rig of a simulator frame, from the truth JSON that
    /// `threadcam-sim render-internal` writes beside the image: `camera_k`, `camera_r`,
    /// `camera_t` (`X_c = R X_w + t`), `laser_plane` (`[[n], d]`, world frame),
    /// `mirrors` (`[{n, d}, ..]`, world frame, I1 then I2), `image_width`,
    /// `image_height`, and `camera_distortion` (`[k1, k2, p1, p2, k3]`; absent or
    /// null: none). The planes are moved to the camera frame with
    /// [`Plane::to_camera`]. `render-internal-step` truth files have the same keys.
    /// The ghost is the renderer's (`scene`, or a step scene's `scene.rig`: `stray` x
    /// `laser_level` above `background`, offset `stray_offset_mm`, twice the stripe's
    /// sigma `hypot(stripe_width_px, blur_px)`) when the frame was drawn with one.
    pub fn from_truth_json_str(text: &str) -> Result<Self, RigError> {
        #[derive(Deserialize)]
        struct TruthMirror {
            n: [f64; 3],
            d: f64,
        }
        #[derive(Deserialize)]
        struct TruthRig {
            camera_k: [[f64; 3]; 3],
            camera_r: [[f64; 3]; 3],
            camera_t: [f64; 3],
            laser_plane: ([f64; 3], f64),
            mirrors: Vec<TruthMirror>,
            image_width: Option<u32>,
            image_height: Option<u32>,
            camera_distortion: Option<[f64; 5]>,
        }
        let v: Value = serde_json::from_str(text)?;
        for key in ["camera_k", "camera_r", "camera_t", "laser_plane", "mirrors"] {
            if v.get(key).is_none() {
                return Err(RigError::MissingKey(key));
            }
        }
        let ghost = truth_ghost(&v);
        let psf_sigma_px = truth_psf(&v);
        let sheet_mm = psf_sigma_px.and_then(|_| {
            v.get("scene")
                .and_then(|s| s.get("sheet_mm").or_else(|| s.get("rig")?.get("sheet_mm")))
                .and_then(Value::as_f64)
        });
        let t: TruthRig = serde_json::from_value(v).map_err(RigError::Json)?;
        let k: Vec<f64> = t.camera_k.iter().flatten().copied().collect();
        let camera = intrinsics_from_matrix(&k)?;
        let r = Matrix3::from_row_slice(&t.camera_r.concat());
        let tr = Vector3::from(t.camera_t);
        let world = |n: [f64; 3], d: f64, what: &'static str| {
            let p = Plane { n, d };
            p.check(what)?;
            Ok::<_, RigError>(p.to_camera(&r, &tr))
        };
        let laser_plane = world(t.laser_plane.0, t.laser_plane.1, "laser_plane")?;
        let [m1, m2] =
            <[TruthMirror; 2]>::try_from(t.mirrors).map_err(|_| RigError::BadPlane("mirrors"))?;
        let mirrors = [world(m1.n, m1.d, "mirrors")?, world(m2.n, m2.d, "mirrors")?];
        let image_size = t.image_width.zip(t.image_height);
        let distortion = t
            .camera_distortion
            .map_or_else(Distortion::default, Distortion::from_array);
        Ok(InternalRig {
            camera,
            distortion,
            image_size,
            laser_plane,
            mirrors,
            ghost,
            psf_sigma_px,
            sheet_mm,
        })
    }

    /// Writes the rig keys into a calibration file's JSON object (other keys kept).
    pub fn merge_into(&self, obj: &mut serde_json::Map<String, Value>) {
        obj.insert(
            "camera_matrix".into(),
            serde_json::json!(self.camera.to_row_major()),
        );
        obj.insert(
            "distortion".into(),
            serde_json::json!(self.distortion.to_array()),
        );
        if let Some((w, h)) = self.image_size {
            obj.insert("image_size".into(), serde_json::json!([w, h]));
        }
        obj.insert("laser_plane".into(), serde_json::json!(self.laser_plane));
        let mirrors: Vec<MirrorRecord> = ["I1", "I2"]
            .iter()
            .zip(&self.mirrors)
            .map(|(name, m)| MirrorRecord {
                name: (*name).into(),
                n: m.n,
                d: m.d,
            })
            .collect();
        obj.insert("mirrors".into(), serde_json::json!(mirrors));
        // A ghost estimated with other mirrors would be stale.
        match &self.ghost {
            Some(g) => obj.insert("ghost".into(), serde_json::json!(g)),
            None => obj.remove("ghost"),
        };
        match self.psf_sigma_px {
            Some(s) => obj.insert("psf_sigma_px".into(), serde_json::json!(s)),
            None => obj.remove("psf_sigma_px"),
        };
        match self.sheet_mm {
            Some(s) => obj.insert("sheet_mm".into(), serde_json::json!(s)),
            None => obj.remove("sheet_mm"),
        };
    }
}

/// The renderer's PSF of a truth file's `scene` (its `blur_px` when the scene's
/// `stripe_model` is `psf`; a distance-model scene, or one without the key, has no
/// blur shift to take off: `None`). A step scene's is in its `rig`.
fn truth_psf(v: &Value) -> Option<f64> {
    let scene = v.get("scene")?;
    let scene = if scene.get("blur_px").is_some() {
        scene
    } else {
        scene.get("rig")?
    };
    if scene.get("stripe_model").and_then(Value::as_str) != Some("psf") {
        return None;
    }
    scene
        .get("blur_px")
        .and_then(Value::as_f64)
        .and_then(|s| check_sigma(s).ok())
}

/// The renderer's ghost of a truth file's `scene` (see
/// [`InternalRig::from_truth_json_str`]); `None` without one, or outside the model's
/// ranges ([`GhostModel::problem`]).
fn truth_ghost(v: &Value) -> Option<GhostModel> {
    // render-internal's scene has the keys at its top, render-internal-step's in
    // its `rig`.
    let scene = v.get("scene")?;
    let scene = if scene.get("stray").is_some() {
        scene
    } else {
        scene.get("rig")?
    };
    let num = |k: &str| scene.get(k).and_then(Value::as_f64);
    let (Some(stray), Some(offset), Some(level), Some(background), Some(width), Some(blur)) = (
        num("stray"),
        num("stray_offset_mm"),
        num("laser_level"),
        num("background"),
        num("stripe_width_px"),
        num("blur_px"),
    ) else {
        return None;
    };
    if stray <= 0.0 {
        return None;
    }
    let stripe_sigma_px = width.hypot(blur);
    let g = GhostModel {
        offset_mm: offset,
        peak: stray * level,
        sigma_px: 2.0 * stripe_sigma_px,
        background,
        stripe_sigma_px,
    };
    // A scene the simulator renders but the model's ranges do not cover (a ghost
    // brighter than 255 levels, an offset beyond the scan): no model, not an error.
    g.problem().is_none().then_some(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_is_an_involution_and_maps_planes() {
        let m = Plane::through(Vector3::new(0.0, -1.0, 1.0), Vector3::new(0.0, 3.0, 5.0)).unwrap();
        let p = Vector3::new(1.5, -2.0, 7.0);
        let q = m.reflect_point(&p);
        assert!((m.reflect_point(&q) - p).norm() < 1e-12);
        assert!((m.distance(&p) + m.distance(&q)).abs() < 1e-12);
        let laser =
            Plane::through(Vector3::new(1.0, 0.2, 0.0), Vector3::new(0.0, 0.0, 9.0)).unwrap();
        let on = Vector3::new(0.0, 0.0, 9.0) + Vector3::new(0.2, -1.0, 0.0) * 3.0;
        assert!(laser.distance(&on).abs() < 1e-12);
        let image = m.reflect_plane(&laser);
        assert!(image.distance(&m.reflect_point(&on)).abs() < 1e-12);
    }

    #[test]
    fn rig_round_trips_through_json_and_rejects_bad_planes() {
        let rig = InternalRig {
            camera: Intrinsics {
                alpha: 3600.0,
                beta: 3600.0,
                gamma: 0.0,
                u0: 719.5,
                v0: 539.5,
            },
            distortion: Distortion::from_array([-0.1, 0.01, 0.0, 0.0, 0.0]),
            image_size: Some((1440, 1080)),
            laser_plane: Plane::through(Vector3::new(1.0, 0.0, 0.3), Vector3::zeros()).unwrap(),
            mirrors: [
                Plane::through(Vector3::new(0.0, 1.0, 1.0), Vector3::new(0.0, 0.0, 100.0)).unwrap(),
                Plane::through(Vector3::new(0.0, -1.0, 1.0), Vector3::new(0.0, 0.0, 100.0))
                    .unwrap(),
            ],
            ghost: Some(GhostModel {
                offset_mm: 1.25,
                peak: 16.0,
                sigma_px: 3.1,
                background: 6.5,
                stripe_sigma_px: 1.5,
            }),
            psf_sigma_px: Some(1.1),
            sheet_mm: Some(0.07),
        };
        let mut obj = serde_json::Map::new();
        obj.insert(
            "homography".into(),
            serde_json::json!([1, 0, 0, 0, 1, 0, 0, 0, 1]),
        );
        rig.merge_into(&mut obj);
        let text = serde_json::to_string(&obj).unwrap();
        let back = InternalRig::from_json_str(&text).unwrap();
        // serde_json's default float parsing may differ from the written value by 1 ulp.
        let close = |a: &Plane, b: &Plane| {
            (a.normal() - b.normal()).norm() < 1e-15 && (a.d - b.d).abs() < 1e-12
        };
        assert!(close(&back.laser_plane, &rig.laser_plane));
        assert!(
            close(&back.mirrors[0], &rig.mirrors[0]) && close(&back.mirrors[1], &rig.mirrors[1])
        );
        assert_eq!(
            (back.camera, back.distortion, back.image_size),
            (rig.camera, rig.distortion, rig.image_size)
        );
        assert_eq!(back.ghost, rig.ghost);
        assert_eq!(
            (back.psf_sigma_px, back.sheet_mm),
            (rig.psf_sigma_px, rig.sheet_mm)
        );
        assert!(text.contains("homography"));
        // A rig file written before issue 19 (no `psf_sigma_px`, no `sheet_mm`) loads
        // with no blur correction; a bad value is refused.
        let mut old = obj.clone();
        old.remove("psf_sigma_px");
        old.remove("sheet_mm");
        let back = InternalRig::from_json_str(&serde_json::to_string(&old).unwrap()).unwrap();
        assert_eq!((back.psf_sigma_px, back.sheet_mm), (None, None));
        for (key, bad) in [
            ("psf_sigma_px", serde_json::json!(-1.0)),
            ("psf_sigma_px", serde_json::json!("1")),
            ("sheet_mm", serde_json::json!(2.0)),
        ] {
            let mut o = obj.clone();
            o.insert(key.into(), bad);
            let r = InternalRig::from_json_str(&serde_json::to_string(&o).unwrap());
            assert!(
                matches!(r, Err(RigError::BadPsf(_)) | Err(RigError::BadSheet(_))),
                "{key}: {r:?}"
            );
        }
        // A ghost out of range or malformed is refused; a rig without one drops a
        // stale key.
        for bad in [
            serde_json::json!({"offset_mm": 9.0, "peak": 16.0, "sigma_px": 3.0, "background": 6.0, "stripe_sigma_px": 1.5}),
            serde_json::json!({"offset_mm": 1.0, "peak": -1.0, "sigma_px": 3.0, "background": 6.0, "stripe_sigma_px": 1.5}),
            serde_json::json!({"offset_mm": 1.0, "peak": 16.0, "sigma_px": 0.0, "background": 6.0, "stripe_sigma_px": 1.5}),
            serde_json::json!({"offset_mm": 1.0, "peak": 16.0}),
        ] {
            let mut o = obj.clone();
            o.insert("ghost".into(), bad);
            let t = serde_json::to_string(&o).unwrap();
            assert!(matches!(
                InternalRig::from_json_str(&t),
                Err(RigError::BadGhost(_))
            ));
        }
        let mut o = obj.clone();
        InternalRig {
            ghost: None,
            ..rig.clone()
        }
        .merge_into(&mut o);
        assert!(!o.contains_key("ghost"));
        let bad = text.replace("\"laser_plane\"", "\"laser_plane_x\"");
        assert!(matches!(
            InternalRig::from_json_str(&bad),
            Err(RigError::MissingKey("laser_plane"))
        ));
        let mut obj2 = obj.clone();
        obj2.insert(
            "laser_plane".into(),
            serde_json::json!({"n": [2.0, 0.0, 0.0], "d": 1.0}),
        );
        let text2 = serde_json::to_string(&obj2).unwrap();
        assert!(matches!(
            InternalRig::from_json_str(&text2),
            Err(RigError::BadPlane("laser_plane"))
        ));
    }
}
