//! The streaming renderer of [`super`]: the scene's geometry, contamination and truth
//! built once, then any row rendered on demand (the image formation of the module doc
//! of [`super`]).

use super::*;

/// A contaminant placed in the image, with its blur and pixel bounding box.
#[derive(Debug, Clone)]
pub(super) struct Placed {
    c: Contaminant,
    sigma: f64,
    bbox: [f64; 4],
}

/// Streaming renderer: renders any row of the frame on demand, without holding the
/// frame (memory O(number of contaminants)). Build once per scene, then call
/// [`RowRenderer::render_row`] for each row, in any order; the result is identical
/// to the corresponding row of [`render`].
#[derive(Debug, Clone)]
pub struct RowRenderer {
    pub(super) scene: Scene,
    pub(super) h: Homography,
    pub(super) map: CameraMap,
    pub(super) profile: Profile,
    /// The 3-D outline (telecentric and pinhole views); `None`: the flat profile.
    pub(super) outline: Option<Box<HelixOutline>>,
    pub(super) sigma: f64,
    pub(super) margin_mm: f64,
    pub(super) max_scale: f64,
    pub(super) placed: Vec<Placed>,
    pub(super) truth: Truth,
    pub(super) img_centre: V2,
    inv_r2: f64,
    /// The PSF integrator ([`BlurModel::Psf`] with a blur); `None`: the distance model.
    pub(super) psf: Option<psf::PsfIntegrator>,
}

impl RowRenderer {
    /// Validate the scene, place the contamination and compute the truth.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        scene.camera.validate()?;
        scene.contamination.validate()?;
        let profile = Profile::new(&scene.thread)?;
        let h = scene
            .camera
            .homography()
            .ok_or_else(|| SceneError::Camera("degenerate homography".into()))?;
        let cam = &scene.camera;
        let map = CameraMap { h, lens: cam.lens };
        let (w, ht) = (cam.width as f64, cam.height as f64);
        // Largest mm-per-px over the image (corners and centre; with a lens also a
        // 33 x 33 grid over the sensor, since the distortion's scale need not peak at
        // the corners), for the search margin and the skip distance.
        let mut max_scale: f64 = 0.0;
        let mut min_scale = f64::INFINITY;
        let corners = [
            (0.0, 0.0),
            (w - 1.0, 0.0),
            (0.0, ht - 1.0),
            (w - 1.0, ht - 1.0),
            (0.5 * w, 0.5 * ht),
        ]
        .map(|(x, y)| V2::new(x, y));
        let grid = lens::field_grid(
            cam.width,
            cam.height,
            if cam.lens.is_some() { 33 } else { 0 },
        );
        for p in corners.into_iter().chain(grid) {
            let j = map.world_jacobian(p);
            // Frobenius norm bounds the largest singular value.
            let f = (j[0][0].powi(2) + j[0][1].powi(2) + j[1][0].powi(2) + j[1][1].powi(2)).sqrt();
            max_scale = max_scale.max(f);
            // Smallest singular value of J.
            let (a, b, c, d) = (j[0][0], j[0][1], j[1][0], j[1][1]);
            let det = (a * d - b * c).abs();
            min_scale = min_scale.min(det / f.max(1e-300));
        }
        let sigma = cam.blur_px;
        let margin_px = BLUR_SUPPORT_SIGMAS * sigma + 1.0;
        let margin_mm = margin_px * max_scale * 1.05;
        if sigma > 0.0 && margin_mm >= 0.5 * scene.thread.pitch_mm {
            return Err(SceneError::Camera(
                "blur too wide for this pitch (6 sigma must be below half a pitch)".into(),
            ));
        }
        let outline = match cam.projection() {
            None => None,
            Some(proj) => Some(Box::new(build_outline(
                &profile, proj, &map, cam, margin_mm, max_scale, min_scale,
            )?)),
        };
        let teeth = truth::teeth(&profile, &map, cam);
        let contaminants = contamination::place(scene, &profile, &map, &teeth)?;
        let placed = contaminants
            .iter()
            .map(|c| {
                let s = (sigma * sigma + c.extra_blur_px * c.extra_blur_px).sqrt();
                let m = (BLUR_SUPPORT_SIGMAS * s + 1.0) * max_scale * 1.05 + c.radius_mm;
                let mut bbox = [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ];
                let (a, b) = (c.a(), c.b());
                let (x0, x1) = (a.x.min(b.x) - m, a.x.max(b.x) + m);
                let (y0, y1) = (a.y.min(b.y) - m, a.y.max(b.y) + m);
                for wc in [
                    V2::new(x0, y0),
                    V2::new(x1, y0),
                    V2::new(x0, y1),
                    V2::new(x1, y1),
                ] {
                    let p = map.to_pixel(wc);
                    bbox = [
                        bbox[0].min(p.x),
                        bbox[1].min(p.y),
                        bbox[2].max(p.x),
                        bbox[3].max(p.y),
                    ];
                }
                // Small margin for the curvature of H between the corners.
                bbox = [bbox[0] - 1.0, bbox[1] - 1.0, bbox[2] + 1.0, bbox[3] + 1.0];
                Placed {
                    c: c.clone(),
                    sigma: s,
                    bbox,
                }
            })
            .collect();
        let truth = truth::build(
            scene,
            &profile,
            &map,
            outline.as_deref().map(|o| &o.helix),
            teeth,
            contaminants,
        );
        let img_centre = V2::new(0.5 * (w - 1.0), 0.5 * (ht - 1.0));
        let inv_r2 = 1.0 / img_centre.dot(img_centre).max(1e-9);
        Ok(Self {
            scene: scene.clone(),
            h,
            map,
            profile,
            outline,
            sigma,
            margin_mm,
            max_scale: max_scale * 1.05,
            placed,
            truth,
            img_centre,
            inv_r2,
            psf: (cam.blur_model == BlurModel::Psf && sigma > 0.0)
                .then(|| psf::PsfIntegrator::new(sigma)),
        })
    }

    /// Frame width (px).
    pub fn width(&self) -> u32 {
        self.scene.camera.width
    }
    /// Frame height (px).
    pub fn height(&self) -> u32 {
        self.scene.camera.height
    }
    /// The scene being rendered.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// The ground truth of the frame.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }
    /// The world -> (undistorted) pixel homography.
    pub fn homography(&self) -> &Homography {
        &self.h
    }
    /// The sensor pixel <-> world map (the homography behind the lens, if any).
    pub fn camera_map(&self) -> &CameraMap {
        &self.map
    }

    /// Render row `y` into `out` (8-bit grey, one byte per pixel). Writes
    /// `min(out.len(), width)` pixels; a row `y >= height` renders the scene's
    /// continuation below the sensor. Never panics.
    pub fn render_row(&self, y: u32, out: &mut [u8]) {
        let key = noise_key(self.scene.seed);
        let noise = self.scene.camera.noise;
        let shot = self.scene.camera.shot;
        let n = out.len().min(self.width() as usize);
        let mut pair = [0.0; 2];
        self.row_values(y, n, |i, v| {
            let mut v = v;
            if noise > 0.0 || shot > 0.0 {
                if i % 2 == 0 {
                    pair = gaussian_pair(key, (i / 2) as u32, y);
                }
                // Read noise and, with `shot`, the photon noise of the expected level
                // (one Gaussian of the summed variance).
                let sigma = if shot > 0.0 {
                    (noise * noise + shot * v.max(0.0)).sqrt()
                } else {
                    noise
                };
                v += sigma * pair[i % 2];
            }
            if let Some(o) = out.get_mut(i) {
                // Round half up on the clamped value (v >= 0 here, so + 0.5 then truncate).
                *o = (v.clamp(0.0, 255.0) + 0.5) as u8;
            }
        });
    }

    /// Render row `y` as noiseless, unquantised grey levels (the expected value of each
    /// pixel). Same length rules as [`RowRenderer::render_row`].
    pub fn render_row_linear(&self, y: u32, out: &mut [f64]) {
        let n = out.len().min(self.width() as usize);
        self.row_values(y, n, |i, v| {
            if let Some(o) = out.get_mut(i) {
                *o = v;
            }
        });
    }

    /// The noiseless grey level at an arbitrary pixel-plane point (px, pixel-centre
    /// convention). Useful to sample the ideal image between pixel centres.
    pub fn linear_at_point(&self, p: V2) -> f64 {
        let w = self.map.to_world(p);
        let (t, _) = self.object_transmittance(w, p);
        let all: Vec<usize> = (0..self.placed.len()).collect();
        self.shade(p, w, t, &all)
    }

    pub(super) fn active(&self, y: u32) -> Vec<usize> {
        let yf = y as f64;
        self.placed
            .iter()
            .enumerate()
            .filter(|(_, p)| yf >= p.bbox[1] && yf <= p.bbox[3])
            .map(|(i, _)| i)
            .collect()
    }

    /// Noiseless values of the first `n` pixels of row `y`, in order. Pixels whose
    /// world point is provably farther than the blur support from the outline are
    /// skipped in runs (their transmittance is exactly 0 or 1).
    pub(super) fn row_values(&self, y: u32, n: usize, mut f: impl FnMut(usize, f64)) {
        let active = self.active(y);
        let yf = y as f64;
        let mut run = 0usize;
        let mut run_t = 1.0;
        for i in 0..n {
            let p = V2::new(i as f64, yf);
            let w = self.map.to_world(p);
            let t = if run > 0 {
                run -= 1;
                run_t
            } else {
                let (t, skip) = self.object_transmittance(w, p);
                if skip > 0 {
                    run = skip;
                    run_t = t;
                }
                t
            };
            f(i, self.shade(p, w, t, &active));
        }
    }

    /// Apply contaminants and vignetting to the rod's transmittance `t` at pixel `p`
    /// (world point `w`).
    pub(super) fn shade(&self, p: V2, w: V2, mut t: f64, active: &[usize]) -> f64 {
        for &k in active {
            let Some(pl) = self.placed.get(k) else {
                continue;
            };
            if p.x >= pl.bbox[0] && p.x <= pl.bbox[2] && p.y >= pl.bbox[1] && p.y <= pl.bbox[3] {
                t *= self.contaminant_transmittance(pl, w, p);
            }
        }
        let cam = &self.scene.camera;
        let r = p - self.img_centre;
        let bg = cam.background * (1.0 - cam.vignetting * r.dot(r) * self.inv_r2);
        cam.object + (bg - cam.object) * t
    }

    /// The rod's blurred transmittance at `p`, and how many following pixels of the
    /// row are certainly beyond the blur support with the same (hard) value.
    pub(super) fn object_transmittance(&self, w: V2, p: V2) -> (f64, usize) {
        let (inside, lb) = self.classify(w);
        let hard = if inside { 0.0 } else { 1.0 };
        if self.sigma <= 0.0 {
            return (hard, 0);
        }
        if lb > self.margin_mm {
            let skip = ((lb - self.margin_mm) / self.max_scale).floor();
            return (
                hard,
                if skip >= 1.0 {
                    skip.min(1e6) as usize
                } else {
                    0
                },
            );
        }
        let (d, n) = self.nearest_normal(w);
        let d_px = d / self.map.mm_per_px_along(p, n);
        let s = if inside { -d_px } else { d_px };
        if let Some(psf) = &self.psf
            && let Some(t) = self
                .psf_value(psf, p, w, inside, d, s, n, true)
                .map(|v| v.t)
        {
            return (t, 0);
        }
        (normal_cdf(s / self.sigma), 0)
    }

    /// [`BlurModel::Psf`]: the 2-D convolution at pixel `p` (world `w`, inside state,
    /// distance `d` mm, signed px distance `s`, normal `n` from the outline to `w`),
    /// with the integrator's counts, or `None` where `Phi(s / sigma)` is exact (the
    /// support disc meets no outline, or only one straight piece of it). `fast: false`
    /// skips the fast paths (tests).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn psf_value(
        &self,
        psf: &psf::PsfIntegrator,
        p: V2,
        w: V2,
        inside: bool,
        d: f64,
        s: f64,
        n: V2,
        fast: bool,
    ) -> Option<psf::PsfValue> {
        let j = self.map.world_jacobian(p);
        // Largest singular value of J (mm per px), with a margin for its variation
        // over the support (perspective, lens).
        let (a, b, c, e) = (j[0][0], j[0][1], j[1][0], j[1][1]);
        let f2 = a * a + b * b + c * c + e * e;
        let det = a * e - b * c;
        let smax =
            (0.5 * (f2 + (f2 * f2 - 4.0 * det * det).max(0.0).sqrt())).sqrt() * PSF_JACOBIAN_MARGIN;
        let reach = psf.support * smax;
        if fast && d >= reach {
            return None;
        }
        let alone = fast
            && match &self.outline {
                None => self.profile.straight_alone(w, reach),
                Some(o) => {
                    let q = w - n * d;
                    o.straight_alone(w, reach, q, n, PSF_STRAIGHT_TOL_PX * smax)
                }
            };
        if alone {
            return None;
        }
        let n_out = self.outward_normal(w, inside, d, n);
        let g = V2::new(a * n_out.x + c * n_out.y, b * n_out.x + e * n_out.y);
        let hint = (g.norm() > 0.0).then(|| psf::HalfPlane { s, m: g.unit() });
        // The sphere tracing's bound: the classify lower bound (a few flops), and the
        // exact distance where that bound is below PSF_EXACT_BELOW_PX.
        let exact_below = PSF_EXACT_BELOW_PX * smax;
        let probe = |q: V2| {
            let wq = self.map.to_world(q);
            let (iq, lb) = self.classify(wq);
            let dq = if lb >= exact_below {
                lb
            } else {
                match &self.outline {
                    Some(o) => o.nearest(wq).0,
                    None => self.profile.nearest(wq).0,
                }
            };
            (iq, dq / smax)
        };
        Some(psf.transmittance(p, probe, hint))
    }

    /// The outward unit normal (world) at the outline point nearest to `w` (distance
    /// `d`, `n` from the outline to `w`). On the outline (`d` below 1e-7 mm) `n` is the
    /// coarse fallback, so the normal is taken from the nearest point of a point
    /// 1e-6 mm off the outline.
    pub(super) fn outward_normal(&self, w: V2, inside: bool, d: f64, n: V2) -> V2 {
        if d >= 1e-7 {
            return if inside { -n } else { n };
        }
        let w2 = w + n * 1e-6;
        let (d2, q2) = match &self.outline {
            Some(o) => o.nearest(w2),
            None => self.profile.nearest(w2),
        };
        if d2 <= 0.0 {
            return n;
        }
        let u = (w2 - q2) * (1.0 / d2);
        if self.classify(w2).0 { -u } else { u }
    }

    /// The [`BlurModel::Psf`] integral at pixel-plane point `p` without the fast paths
    /// (`None` without a blur): for tests against the fast path and brute force.
    pub fn psf_integral_at(&self, p: V2) -> Option<f64> {
        let psf = psf::PsfIntegrator::new(self.sigma);
        if self.sigma <= 0.0 {
            return None;
        }
        let w = self.map.to_world(p);
        let (inside, _) = self.classify(w);
        let (d, n) = self.nearest_normal(w);
        let d_px = d / self.map.mm_per_px_along(p, n);
        let s = if inside { -d_px } else { d_px };
        self.psf_value(&psf, p, w, inside, d, s, n, false)
            .map(|v| v.t)
    }

    /// The rod's hard transmittance at pixel-plane point `p` (1 outside, 0 inside):
    /// the renderer's own inside test, for brute-force checks of the blur.
    pub fn hard_transmittance_at(&self, p: V2) -> f64 {
        if self.classify(self.map.to_world(p)).0 {
            0.0
        } else {
            1.0
        }
    }

    /// The rod's blurred transmittance at pixel-plane point `p` as the renderer
    /// evaluates it (the scene's blur model; no contaminants, no vignetting).
    pub fn transmittance_at(&self, p: V2) -> f64 {
        self.object_transmittance(self.map.to_world(p), p).0
    }

    /// Is world point `w` inside the rod's outline (the 3-D outline for the
    /// telecentric and pinhole views, the axial profile for the flat view), and a
    /// lower bound of its distance to it (mm).
    pub(super) fn classify(&self, w: V2) -> (bool, f64) {
        match &self.outline {
            Some(o) => o.classify(w),
            None => self.profile.classify(w),
        }
    }

    /// The distance (mm) from `w` to the outline and the unit normal there, pointing
    /// from the outline to `w`.
    pub(super) fn nearest_normal(&self, w: V2) -> (f64, V2) {
        let (d, q) = match &self.outline {
            Some(o) => o.nearest(w),
            None => self.profile.nearest(w),
        };
        let n = if d > 1e-12 {
            (w - q) * (1.0 / d)
        } else {
            match &self.outline {
                Some(o) => o.fallback_normal(w),
                None => self.profile.fallback_normal(w),
            }
        };
        (d, n)
    }

    /// The signed distance (px, positive outside the rod) from pixel `p` to the
    /// rod's outline, as the renderer evaluates it for the blur (the 3-D outline for
    /// the telecentric and pinhole views, the axial profile for the flat view).
    pub fn signed_distance_px(&self, p: V2) -> f64 {
        let w = self.map.to_world(p);
        let (inside, _) = self.classify(w);
        let (d, n) = self.nearest_normal(w);
        let d_px = d / self.map.mm_per_px_along(p, n);
        if inside { -d_px } else { d_px }
    }

    /// The exact outline seen in the plate plane at plate `x` (mm): `[Y_low, Y_up]`,
    /// `None` for the flat view.
    pub fn outline_at(&self, x: f64) -> Option<[f64; 2]> {
        self.outline.as_ref().map(|o| {
            [
                o.helix.outline_y(x, helix::Side::Low),
                o.helix.outline_y(x, helix::Side::Up),
            ]
        })
    }

    pub(super) fn contaminant_transmittance(&self, pl: &Placed, w: V2, p: V2) -> f64 {
        let c = &pl.c;
        let q = geometry::nearest_on_segment(w, c.a(), c.b());
        let dq = (w - q).norm();
        let d = dq - c.radius_mm;
        let n = if dq > 1e-12 {
            (w - q) * (1.0 / dq)
        } else {
            V2::new(1.0, 0.0)
        };
        let d_px = d / self.map.mm_per_px_along(p, n);
        let cover = if pl.sigma > 0.0 {
            normal_cdf(-d_px / pl.sigma)
        } else if d_px < 0.0 {
            1.0
        } else {
            0.0
        };
        1.0 - c.opacity * cover
    }
}

/// Build the 3-D outline over the plate X range the sensor sees (plus a margin).
fn build_outline(
    profile: &Profile,
    proj: view::Proj,
    map: &CameraMap,
    cam: &CameraParams,
    margin_mm: f64,
    max_scale: f64,
    min_scale: f64,
) -> Result<HelixOutline, SceneError> {
    let (w, h) = (cam.width as f64, cam.height as f64);
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let n = 64;
    for i in 0..=n {
        let t = i as f64 / n as f64;
        for p in [
            V2::new(-0.5 + t * w, -0.5),
            V2::new(-0.5 + t * w, h - 0.5),
            V2::new(-0.5, -0.5 + t * h),
            V2::new(w - 0.5, -0.5 + t * h),
        ] {
            let x = map.to_world(p).x;
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(SceneError::Camera(
            "the sensor does not see the plate plane".into(),
        ));
    }
    let m = margin_mm + 64.0 * max_scale;
    let (lo, hi) = (lo - m, hi + m);
    if let view::Proj::Pin { c } = proj
        && c[1].hypot(c[2]) <= 1.05 * profile.r_maj
    {
        return Err(SceneError::Camera(
            "the pinhole camera must be outside the thread (camera distance > 1.05 x major radius)"
                .into(),
        ));
    }
    let helix = Helix::of_profile(profile, proj);
    let kmax = proj.kappa(lo).abs().max(proj.kappa(hi).abs());
    let slope = helix.radial.max_slope();
    if kmax > 0.0 && kmax * slope >= 0.9 {
        return Err(SceneError::Camera(format!(
            "view too oblique for these flanks: |kappa| {kmax:.3} times max |r'| {slope:.3} must be < 0.9"
        )));
    }
    let tol = 0.0004 * min_scale;
    Ok(HelixOutline::new(
        helix,
        lo,
        hi,
        profile.start,
        profile.end,
        tol,
    ))
}
