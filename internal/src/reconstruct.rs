//! From a stripe pixel to the real 3D point on the thread (seed 001 sec. 4.1, Eq. 4-9).
//!
//! ```text
//! (u, v) px ─► K^-1, undistort ─► ray X = s v from the camera centre (Eq. 7: O_c = 0)
//!           ─► face: the prism face the ray meets (below)
//!           ─► s = d / (n . v) on the laser plane (Eq. 4-6)
//!           ─► P = s v, the virtual point behind the mirror
//!           ─► P' = M P, un-mirrored (Eq. 8; M = [I - 2nn^T, 2dn] is an involution)
//! ```
//!
//! Everything is in the camera frame, mm. Eq. 9 of the seed composes the same chain
//! forwards. `laser_plane` is the plane of the emitted fan (seed 4.2 b calibrates it
//! with the prism out). Face `k` reflects the fan onto the wall: the lit real points
//! lie in `M_k(laser_plane)`, so their mirror images, the virtual points the camera
//! sees along straight rays, lie in `M_k(M_k(laser_plane)) = laser_plane` itself.
//! Hence the straight ray meets the laser plane at the virtual point (seed Eq. 6),
//! and reflecting it back (Eq. 8) gives the real point, with no mirror hit point. (In
//! the seed's rig the fan is perpendicular to the prism edge, so each face maps it
//! onto itself and the distinction vanishes; a tilted fan keeps it: unit test.)
//!
//! # Which face
//!
//! The prism is a convex wedge: the solid behind both mirror planes, `n_i . X < d_i`,
//! with the camera in front of both (`n_i . 0 > d_i`, i.e. `d_i < 0`; each normal is
//! oriented so, which does not change the reflection). A ray from outside enters the wedge through
//! the face whose plane it crosses last: among the faces it approaches
//! (`n_i . v < 0`), the one with the larger ray parameter `s_i = d_i / (n_i . v)`.
//! The boundary `s_1 = s_2` is the plane through the camera centre and the ridge (the
//! intersection line of the two mirrors), so the ridge's image splits the image into
//! the I1 half (the left side of the longitudinal section) and the I2 half. A ray that
//! approaches only one plane never enters the wedge: it misses the prism.
//!
//! A stripe centre is not an exact pixel: within a few px of the ridge's image its
//! ray's face may not be the one its light came through, and its column may hold the
//! other side's stripe too. The measurement leaves such centres out
//! ([`Reconstructor::points`]); the ghost's centre line takes their face from the
//! stripe they continue ([`Reconstructor::faced_points`]).

use super::rig::{InternalRig, Plane};
use nalgebra::Vector3;

/// The mirror (prism face) and side of the longitudinal section a pixel shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Face {
    /// Mirror I1: the left side of the section.
    I1,
    /// Mirror I2: the right side.
    I2,
}

impl Face {
    /// Both faces, I1 first (the order of [`InternalRig::mirrors`]).
    pub const BOTH: [Face; 2] = [Face::I1, Face::I2];

    /// Index into [`InternalRig::mirrors`].
    pub fn index(self) -> usize {
        match self {
            Face::I1 => 0,
            Face::I2 => 1,
        }
    }

    /// "left" or "right".
    pub fn side(self) -> &'static str {
        match self {
            Face::I1 => "left",
            Face::I2 => "right",
        }
    }

    /// "I1" or "I2".
    pub fn name(self) -> &'static str {
        match self {
            Face::I1 => "I1",
            Face::I2 => "I2",
        }
    }
}

/// A reconstructed stripe point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RealPoint {
    /// The pixel it came from (px).
    pub px: [f64; 2],
    /// The face that shows it.
    pub face: Face,
    /// The virtual point behind the mirror (camera frame, mm).
    pub virtual_mm: Vector3<f64>,
    /// The real point on the thread, in the laser plane (camera frame, mm).
    pub real_mm: Vector3<f64>,
    /// The image's Jacobian at the real point, `d pixel / d real_mm` (px per mm, rows
    /// u and v), when the extractor's errors have a direction in the image and the
    /// profile fit is to measure along it (`parameters::ImageErrors`,
    /// [`Reconstructor::with_jacobian`]); `None`: distances in mm.
    pub px_per_mm: Option<[[f64; 3]; 2]>,
}

/// Why a pixel has no 3D point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PixelError {
    /// Not finite, or where the distortion model cannot be inverted.
    #[error("pixel cannot be undistorted")]
    Undistort,
    /// The ray does not enter the prism wedge.
    #[error("ray misses the prism")]
    MissesPrism,
    /// The ray is parallel to the laser plane or meets it behind the camera.
    #[error("ray does not meet the laser plane in front of the camera")]
    MissesLaserPlane,
}

/// Why a rig cannot reconstruct anything (bad calibration: exit 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReconstructError {
    /// A mirror plane passes through the camera centre (or is not finite).
    #[error("rig: a mirror plane passes through the camera centre")]
    CameraOnMirror,
    /// The two mirrors are parallel: no ridge, no wedge.
    #[error("rig: the two mirror planes are parallel")]
    ParallelMirrors,
}

/// Centres within this many px (in x and y) of the prism's ridge in the image are left
/// out of the measurement ([`Reconstructor::points`]) and take their face from their
/// neighbours for the ghost's centre line ([`Reconstructor::faced_points`]) ...
pub const RIDGE_CLEARANCE_PX: f64 = 4.0;

/// ... the nearest centre clear of the ridge, if it is this near (px).
pub const RIDGE_NEIGHBOUR_PX: f64 = 8.0;

/// The reconstruction of one rig (mirror normals oriented towards the camera).
#[derive(Clone, Debug)]
pub struct Reconstructor {
    rig: InternalRig,
}

impl Reconstructor {
    /// Checks the rig's geometry and precomputes the laser plane's mirror images.
    pub fn new(rig: &InternalRig) -> Result<Self, ReconstructError> {
        // Orient each mirror towards the camera (a reflection does not depend on the
        // normal's sign); a plane through the camera centre cannot be a prism face.
        let mut rig = rig.clone();
        for m in &mut rig.mirrors {
            if m.d.is_nan() || m.d.abs() <= 1e-9 {
                return Err(ReconstructError::CameraOnMirror);
            }
            if m.d > 0.0 {
                *m = Plane {
                    n: [-m.n[0], -m.n[1], -m.n[2]],
                    d: -m.d,
                };
            }
        }
        if rig.mirrors[0]
            .normal()
            .cross(&rig.mirrors[1].normal())
            .norm()
            < 1e-9
        {
            return Err(ReconstructError::ParallelMirrors);
        }
        Ok(Reconstructor { rig })
    }

    /// The rig.
    pub fn rig(&self) -> &InternalRig {
        &self.rig
    }

    /// The camera ray of a (distorted) pixel: `(x, y, 1)` in normalised coordinates.
    pub fn ray(&self, u: f64, v: f64) -> Result<Vector3<f64>, PixelError> {
        let (xd, yd) = self.rig.camera.normalise(u, v);
        let (x, y) = self
            .rig
            .distortion
            .undistort(xd, yd)
            .ok_or(PixelError::Undistort)?;
        Ok(Vector3::new(x, y, 1.0))
    }

    /// The face a ray enters the prism through (module doc).
    pub fn face_of(&self, dir: &Vector3<f64>) -> Result<Face, PixelError> {
        let mut best: Option<(f64, Face)> = None;
        for f in Face::BOTH {
            let m = &self.rig.mirrors[f.index()];
            let den = m.normal().dot(dir);
            if den.is_nan() || den >= 0.0 {
                return Err(PixelError::MissesPrism);
            }
            let s = m.d / den;
            if best.is_none_or(|(b, _)| s > b) {
                best = Some((s, f));
            }
        }
        best.map(|(_, f)| f).ok_or(PixelError::MissesPrism)
    }

    /// The real point of a pixel, through the face that shows it.
    pub fn point(&self, u: f64, v: f64) -> Result<RealPoint, PixelError> {
        let dir = self.ray(u, v)?;
        let face = self.face_of(&dir)?;
        self.point_via(u, v, &dir, face)
    }

    /// The real point of a pixel through a given face (seed Eq. 4-8).
    pub fn point_via(
        &self,
        u: f64,
        v: f64,
        dir: &Vector3<f64>,
        face: Face,
    ) -> Result<RealPoint, PixelError> {
        let s = self
            .rig
            .laser_plane
            .ray_parameter(dir)
            .ok_or(PixelError::MissesLaserPlane)?;
        let virtual_mm = dir * s;
        let real_mm = self.rig.mirrors[face.index()].reflect_point(&virtual_mm);
        Ok(RealPoint {
            px: [u, v],
            face,
            virtual_mm,
            real_mm,
            px_per_mm: None,
        })
    }

    /// `p` with [`RealPoint::px_per_mm`] filled in (central differences of
    /// [`Reconstructor::project`] over 1 um); unchanged where a step leaves the image
    /// model.
    pub fn with_jacobian(&self, p: RealPoint) -> RealPoint {
        const H_MM: f64 = 1e-3;
        let mut j = [[0.0; 3]; 2];
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = H_MM;
            let (Some(a), Some(b)) = (
                self.project(&(p.real_mm + e), p.face),
                self.project(&(p.real_mm - e), p.face),
            ) else {
                return p;
            };
            j[0][k] = (a[0] - b[0]) / (2.0 * H_MM);
            j[1][k] = (a[1] - b[1]) / (2.0 * H_MM);
        }
        RealPoint {
            px_per_mm: Some(j),
            ..p
        }
    }

    /// The pixel of a real point seen through `face` (the forward model, seed Eq. 9):
    /// mirror it, project, distort. `None` behind the camera.
    pub fn project(&self, real_mm: &Vector3<f64>, face: Face) -> Option<[f64; 2]> {
        self.project_virtual(&self.rig.mirrors[face.index()].reflect_point(real_mm))
    }

    /// The pixel of a point in the camera frame (mm, a virtual point behind a mirror):
    /// project, distort. `None` behind the camera.
    pub fn project_virtual(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        if p.z.is_nan() || p.z <= 1e-9 {
            return None;
        }
        let (xd, yd) = self.rig.distortion.distort(p.x / p.z, p.y / p.z);
        let (u, v) = self.rig.camera.denormalise(xd, yd);
        (u.is_finite() && v.is_finite()).then_some([u, v])
    }

    /// Whether the pixels [`RIDGE_CLEARANCE_PX`] diagonally around `(x, y)` all enter
    /// the prism by `face`: a centre there is clear of the ridge (and of the prism's
    /// outer edges).
    pub fn clear_of_ridge(&self, x: f64, y: f64, face: Face) -> bool {
        let r = RIDGE_CLEARANCE_PX;
        [(-r, -r), (r, -r), (-r, r), (r, r)].iter().all(|(dx, dy)| {
            self.ray(x + dx, y + dy)
                .and_then(|d| self.face_of(&d))
                .is_ok_and(|f| f == face)
        })
    }

    /// The real points of a stripe's centres, each through the face its light came by
    /// (for the ghost's centre line, which needs the stripe whole).
    ///
    /// Near the prism's ridge the stripe straddles both faces, and the face a pixel's
    /// ray enters by may not be the one its light came through (the stripe's blur, and
    /// the centre's error, cross the ridge's image): a ray-faced point there is
    /// reconstructed through the wrong mirror, millimetres off. A centre not
    /// [`Self::clear_of_ridge`] takes the face of the nearest centre that is (within
    /// [`RIDGE_NEIGHBOUR_PX`]), the stripe it continues; without one it is `None`. So
    /// is a centre without a 3D point. One entry per centre, in order.
    pub fn faced_points(&self, centres: &[[f64; 2]]) -> Vec<Option<RealPoint>> {
        let first: Vec<Option<(RealPoint, bool)>> = centres
            .iter()
            .map(|&[x, y]| {
                let point = self.point(x, y).ok()?;
                Some((point, self.clear_of_ridge(x, y, point.face)))
            })
            .collect();
        let clear: Vec<usize> = (0..centres.len())
            .filter(|&i| first[i].as_ref().is_some_and(|f| f.1))
            .collect();
        centres
            .iter()
            .zip(&first)
            .map(|(c, f)| {
                let (point, is_clear) = f.as_ref()?;
                if *is_clear {
                    return Some(*point);
                }
                let d2 =
                    |j: &usize| (centres[*j][0] - c[0]).powi(2) + (centres[*j][1] - c[1]).powi(2);
                let j = clear.iter().min_by(|a, b| d2(a).total_cmp(&d2(b)))?;
                if d2(j) > RIDGE_NEIGHBOUR_PX * RIDGE_NEIGHBOUR_PX {
                    return None;
                }
                let face = first[*j].as_ref()?.0.face;
                if face == point.face {
                    return Some(*point);
                }
                let dir = self.ray(c[0], c[1]).ok()?;
                self.point_via(c[0], c[1], &dir, face).ok()
            })
            .collect()
    }

    /// Reconstructs the pixel points to measure; the ones left out are counted, not
    /// returned: those without a 3D point, and those not [`Self::clear_of_ridge`].
    /// Within a few px of the ridge's image a centre's column may hold the other
    /// face's stripe as well as its own (the two sides' stripes meet there), so even
    /// through the right face its point is tens to hundreds of um off (rendered frames:
    /// 15-300 um on the 8-10 such centres of a frame), too little for the form fit's
    /// rejection to be sure to catch; through the ray's face, millimetres.
    pub fn points(&self, px: &[(f64, f64)]) -> (Vec<RealPoint>, Dropped) {
        let mut out = Vec::with_capacity(px.len());
        let mut dropped = Dropped::default();
        for &(u, v) in px {
            match self.point(u, v) {
                Ok(p) if self.clear_of_ridge(u, v, p.face) => out.push(p),
                Ok(_) => dropped.beside_ridge += 1,
                Err(_) => dropped.outside_prism += 1,
            }
        }
        (out, dropped)
    }
}

/// Centres a measurement leaves out, by why (JSON `points.outside_prism`,
/// `points.beside_ridge`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Dropped {
    /// Without a 3D point (outside the prism, off the laser plane), or without the
    /// image Jacobian the form fit's image metric needs.
    pub outside_prism: usize,
    /// Beside the prism's ridge or its edges ([`Reconstructor::points`]).
    pub beside_ridge: usize,
}

impl Dropped {
    /// All centres left out.
    pub fn total(&self) -> usize {
        self.outside_prism + self.beside_ridge
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use threadcam_host::calib::camera::Intrinsics;
    use threadcam_host::calib::distortion::Distortion;

    /// A prism ahead of the camera (ridge along x at z = 100 mm) and a laser fan
    /// tilted against the ridge, so that neither face maps the fan onto itself.
    fn tilted_rig() -> InternalRig {
        let ridge = Vector3::new(0.0, 0.0, 100.0);
        InternalRig {
            camera: Intrinsics {
                alpha: 3000.0,
                beta: 3000.0,
                gamma: 0.0,
                u0: 640.0,
                v0: 480.0,
            },
            distortion: Distortion::from_array([-0.05, 0.01, 0.0, 0.0, 0.0]),
            image_size: Some((1280, 960)),
            laser_plane: Plane::through(Vector3::new(1.0, 0.15, 0.1), ridge).unwrap(),
            mirrors: [
                Plane::through(Vector3::new(0.0, 1.0, -1.0), ridge).unwrap(),
                Plane::through(Vector3::new(0.0, -1.0, -1.0), ridge).unwrap(),
            ],
            ghost: None,
            psf_sigma_px: None,
            sheet_mm: None,
        }
    }

    #[test]
    fn a_centre_beside_the_ridge_is_faced_by_its_stripe_and_left_out_of_the_measurement() {
        let r = Reconstructor::new(&tilted_rig()).unwrap();
        // The ridge's image is the row v0 = 480 (the ridge is the line y = 0, z = 100).
        // A stripe down column 700 from row 460.25 that ends 1.75 px past the ridge
        // (quarter rows: no probe falls on the ridge itself).
        let centres: Vec<[f64; 2]> = (0..=43)
            .map(|k| [700.0, 460.25 + 0.5 * f64::from(k)])
            .collect();
        let ray_faced: Vec<RealPoint> = centres
            .iter()
            .map(|c| r.point(c[0], c[1]).unwrap())
            .collect();
        let faced = r.faced_points(&centres);
        let stripe_face = ray_faced[0].face;
        let last = centres.len() - 1;
        assert_ne!(
            ray_faced[last].face, stripe_face,
            "the last centre's ray crosses"
        );
        for (k, p) in faced.iter().enumerate() {
            let p = p.expect("every centre has a clear neighbour within 8 px");
            assert_eq!(p.face, stripe_face, "centre {k}");
            if centres[k][1] < 480.0 - RIDGE_CLEARANCE_PX {
                // Clear of the ridge: the ray's own point.
                assert_eq!(p.real_mm, ray_faced[k].real_mm);
            }
        }
        let dir = r.ray(centres[last][0], centres[last][1]).unwrap();
        let via = r
            .point_via(centres[last][0], centres[last][1], &dir, stripe_face)
            .unwrap();
        assert_eq!(faced[last].unwrap().real_mm, via.real_mm);
        assert!(
            (via.real_mm - ray_faced[last].real_mm).norm() > 1.0,
            "mm off"
        );
        // A lone centre on the ridge has no stripe to take a face from, nor one whose
        // nearest clear centre is 9 px away; at 7 px it takes that centre's face.
        assert_eq!(r.faced_points(&[[700.0, 480.5]]), vec![None]);
        let far = r.faced_points(&[[700.0, 470.5], [700.0, 479.5]]);
        assert!(far[0].is_some() && far[1].is_none(), "{far:?}");
        let near = r.faced_points(&[[700.0, 474.5], [700.0, 481.5]]);
        assert_eq!(near[1].map(|p| p.face), Some(stripe_face));
        // points() leaves out what is not clear of the ridge, and keeps the rest as
        // the ray's own points.
        let px: Vec<(f64, f64)> = centres.iter().map(|c| (c[0], c[1])).collect();
        let (pts, dropped) = r.points(&px);
        let clear = centres
            .iter()
            .filter(|c| r.clear_of_ridge(c[0], c[1], stripe_face))
            .count();
        // Rows 460.25-475.75: their probes 4 px down stay above the ridge's row 480.
        assert_eq!(clear, 32);
        assert_eq!(pts.len(), clear);
        assert_eq!(
            dropped,
            Dropped {
                outside_prism: 0,
                beside_ridge: centres.len() - clear
            }
        );
        for (p, q) in pts.iter().zip(&ray_faced) {
            assert_eq!(p.real_mm, q.real_mm);
        }
    }

    #[test]
    fn a_lit_wall_point_is_recovered_through_either_face_with_a_tilted_fan() {
        let rig = tilted_rig();
        let r = Reconstructor::new(&rig).unwrap();
        let mut checked = 0;
        for (k, face) in Face::BOTH.iter().enumerate() {
            let m = rig.mirrors[k];
            // The fan reflected by face k lights the wall in M_k(fan).
            let lit = m.reflect_plane(&rig.laser_plane);
            assert!(
                (lit.normal() - rig.laser_plane.normal()).norm() > 1e-3,
                "the test needs a fan the face does not map onto itself"
            );
            for (a, b) in [(5.0, 30.0), (12.0, 45.0), (20.0, 60.0)] {
                // A real point of the lit plane on face k's reflecting side (the wall).
                let y = if k == 0 { b } else { -b };
                let n = lit.normal();
                let x = (lit.d - n.y * y - n.z * (100.0 + a)) / n.x;
                let p = Vector3::new(x, y, 100.0 + a);
                assert!(lit.distance(&p).abs() < 1e-9);
                let px = r.project(&p, *face).unwrap();
                let got = r.point(px[0], px[1]).unwrap();
                assert_eq!(got.face, *face);
                assert!(
                    (got.real_mm - p).norm() < 1e-9,
                    "face {face:?}: {:?} vs {p:?}",
                    got.real_mm
                );
                checked += 1;
            }
        }
        assert_eq!(checked, 6);
    }
}
