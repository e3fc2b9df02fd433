//! The laser-step (b) and mirror-step (c) views of [`super`]: boards and targets
//! placed in the rig, the stripe and the mirror images rendered with their truth.

use super::*;

/// Board pose of a laser-step placement: world rotation and the world point of the
/// pattern origin.
fn board_world(b: &BoardPlacement, t: &TargetPattern) -> (Matrix3<f64>, V3) {
    // Unrotated: pattern x -> world Y, y -> world X, z -> world -Z (printed side up).
    let r0 = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let r = rot_deg(V3::x(), b.tilt_x_deg)
        * rot_deg(V3::y(), b.tilt_y_deg)
        * r0
        * rot_deg(V3::z(), b.spin_deg);
    let [x0, y0, x1, y1] = t.extent();
    let centre = V3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
    let origin = V3::from(b.centre_mm) - r * centre;
    (r, origin)
}

type LaserOut = (LaserViewTruth, GrayImage, GrayImage);

pub(super) fn laser_view(
    bench: &Bench,
    s: &CalibScene,
    b: &BoardPlacement,
    laser_world: &WPlane,
    k: usize,
) -> Result<LaserOut, InternalError> {
    let (rw, ow) = board_world(b, &s.laser_target);
    let surf = Surface {
        r: bench.r * rw,
        t: bench.r * ow + bench.t,
        paper: paper_of(&s.laser_target),
        via: None,
    };
    let bad = |m: String| InternalError::Rig(format!("laser board {k}: {m}"));
    // Every pattern point in the image; the printed side towards the camera.
    if surf.normal().dot(&surf.t) <= 0.0 {
        return Err(bad("the camera sees the board's back".into()));
    }
    let pts: Vec<[f64; 2]> = s
        .laser_target
        .points()
        .iter()
        .map(|p| {
            bench
                .project(&surf.point(*p))
                .filter(|q| bench.in_image(*q))
        })
        .collect::<Option<_>>()
        .ok_or_else(|| bad("a board point lies outside the image".into()))?;
    let laser = bench.rig.laser;
    let half_fan = bench.rig.half_fan;
    let normal_w = rw.column(2).into_owned();
    let lit = |p_w: &V3| {
        let inc = p_w - laser;
        let in_fan = inc.y.abs().atan2(-inc.z) <= half_fan + 1e-12;
        // The printed side (-z of the board) faces the laser.
        in_fan && (laser - p_w).dot(&normal_w) < 0.0
    };
    // In-plane gradient of the laser plane's signed distance, board coordinates.
    let g_w = laser_world.n - laser_world.n.dot(&normal_w) * normal_w;
    let g_len = g_w.norm();
    if g_len < 1e-6 {
        return Err(bad("the board is parallel to the laser plane".into()));
    }
    let g_b = rw.transpose() * (g_w / g_len);
    let gdir = [g_b.x, g_b.y].map(|x| x / g_b.x.hypot(g_b.y));
    let sigma = s.rig.stripe_width_px.hypot(s.imaging.blur_px);
    let im = &s.imaging;
    let pattern = s.laser_target;
    let surfaces = [surf];
    let board = bench.render(
        &surfaces,
        false,
        im,
        s.background,
        s.seed ^ (2 * k as u64 + 1) << 8,
        {
            |_, p, j, light| {
                let q = pattern.blackness(p, j, im.blur_px);
                light + (im.black - light) * q
            }
        },
    );
    let ratio = if im.white > 0.0 {
        im.black / im.white
    } else {
        0.0
    };
    // The centre line (laser plane ∩ board) and the sheet's direction within the
    // board: `dS/dx = g / |g|^2` moves a point by `x` mm off the laser plane.
    let dir_w = laser_world.n.cross(&normal_w).normalize();
    let across_w = g_w / (g_len * g_len);
    // A point on both planes: the board centre moved along g within the board.
    let centre_w = V3::from(b.centre_mm);
    let p0 = centre_w - (g_w / g_len) * (laser_world.signed_distance(&centre_w) / g_len);
    let proj = |p_w: &V3| bench.project(&(bench.r * p_w + bench.t));
    let local = |p_w: &V3| {
        let q = rw.transpose() * (p_w - ow);
        [q.x, q.y]
    };
    let sheet = s.rig.sheet_mm;
    let psf = s.rig.stripe_model == StripeModel::Psf;
    // The band's image at a centre-line point: `a = Q_x` and the line's image
    // tangent `Q_t` (px per mm), by central differences of `h` mm.
    let h = SHEET_DIFF_MM;
    let band_at = |p_w: &V3| -> Option<([f64; 2], [f64; 2], [f64; 2])> {
        let c = proj(p_w)?;
        let (xp, xm) = (proj(&(p_w + across_w * h))?, proj(&(p_w - across_w * h))?);
        let (tp, tm) = (proj(&(p_w + dir_w * h))?, proj(&(p_w - dir_w * h))?);
        let a = [(xp[0] - xm[0]) / (2.0 * h), (xp[1] - xm[1]) / (2.0 * h)];
        let t = [(tp[0] - tm[0]) / (2.0 * h), (tp[1] - tm[1]) / (2.0 * h)];
        Some((c, a, t))
    };
    let unit_normal = |t: [f64; 2]| {
        let l = t[0].hypot(t[1]);
        [-t[1] / l, t[0] / l]
    };
    let width_at = |a: [f64; 2], n: [f64; 2]| {
        if psf {
            let an = sheet * (a[0] * n[0] + a[1] * n[1]);
            (im.blur_px * im.blur_px + an * an).sqrt()
        } else {
            sigma
        }
    };
    let [x0, y0, x1, y1] = pattern.extent();
    let reach = (x1 - x0).hypot(y1 - y0);
    let stripe = if psf {
        let (w, hgt) = (bench.w as u32, bench.h as u32);
        let Some((_, _, t0)) = band_at(&p0) else {
            return Err(bad("the stripe's centre is not imaged".into()));
        };
        // About 0.05 px between samples in the image.
        let step = 0.05 / t0[0].hypot(t0[1]).max(1e-9);
        let n = (reach / step).ceil() as i64;
        let ident = [[1.0, 0.0], [0.0, 1.0]];
        // (sample on white paper, its albedo, its tangent per sample)
        let mut raw: Vec<(BandSample, f64, [f64; 2])> = Vec::new();
        for i in -n..=n {
            let p_w = p0 + dir_w * (i as f64 * step);
            let q = local(&p_w);
            if !(surf.on_paper(q) && lit(&p_w)) {
                continue;
            }
            let Some((c, a, t)) = band_at(&p_w) else {
                continue;
            };
            // Image area per dz dx at x = -h, +h (D), the surface's is 1 / |g|.
            let d_at = |x: f64| -> Option<f64> {
                let p = p_w + across_w * x;
                let (tp, tm) = (proj(&(p + dir_w * h))?, proj(&(p - dir_w * h))?);
                let tt = [(tp[0] - tm[0]) / (2.0 * h), (tp[1] - tm[1]) / (2.0 * h)];
                Some((tt[0] * a[1] - tt[1] * a[0]).abs())
            };
            let d0 = (t[0] * a[1] - t[1] * a[0]).abs();
            let (Some(dp), Some(dm)) = (d_at(h), d_at(-h)) else {
                continue;
            };
            if d0.is_nan() || d0 <= 0.0 {
                continue;
            }
            // The fan's angle per mm along the line, seen from the laser.
            let r = p_w - bench.rig.laser;
            let dphi = r.cross(&dir_w).norm() / r.norm_squared();
            let albedo = 1.0 - (1.0 - ratio) * pattern.blackness(q, &ident, 0.0);
            raw.push((
                BandSample {
                    c,
                    a,
                    w: dphi * d0 * g_len * step,
                    d1: (dp - dm) / (2.0 * h * d0),
                },
                albedo,
                [t[0] * step, t[1] * step],
            ));
        }
        let mut peaks: Vec<f64> = raw
            .iter()
            .filter_map(|(b, _, t)| optics::line_peak(b, *t, sheet, im.blur_px))
            .collect();
        peaks.sort_by(f64::total_cmp);
        let scale = match peaks.get(peaks.len() * 99 / 100) {
            Some(&m) if m > 0.0 => s.laser_level / m,
            _ => 0.0,
        };
        let bands: Vec<BandSample> = raw
            .iter()
            .map(|(b, albedo, _)| BandSample {
                w: b.w * albedo * scale,
                ..*b
            })
            .collect();
        let mut buf = vec![0.0; bench.w * bench.h];
        optics::splat(&bands, sheet, im.blur_px, w, hgt, &mut buf);
        finish(
            w,
            hgt,
            |k| s.dark_level + buf.get(k).copied().unwrap_or(0.0),
            im.noise,
            s.seed ^ (2 * k as u64 + 2) << 8,
        )
    } else {
        bench.render(
            &surfaces,
            false,
            &Imaging {
                light_gradient: 0.0,
                vignetting: 0.0,
                ..im.clone()
            },
            s.dark_level,
            s.seed ^ (2 * k as u64 + 2) << 8,
            |_, p, j, _| {
                let p_c = surf.point(p);
                let p_w = bench.to_world(&p_c);
                let mut v = s.dark_level;
                if lit(&p_w) {
                    let dist = laser_world.signed_distance(&p_w) / g_len;
                    let d = px_distance(dist, gdir, j);
                    if d.abs() < 8.0 * sigma {
                        let albedo = 1.0 - (1.0 - ratio) * pattern.blackness(p, j, im.blur_px);
                        v += s.laser_level * albedo * (-d * d / (2.0 * sigma * sigma)).exp();
                    }
                }
                v
            },
        )
    };
    // Truth samples of the centre line on the printed area.
    let n = (reach / STRIPE_TRUTH_STEP_MM).ceil() as i64;
    let mut samples = Vec::new();
    for i in -n..=n {
        let p_w = p0 + dir_w * (i as f64 * STRIPE_TRUTH_STEP_MM);
        let q = local(&p_w);
        if !((x0..=x1).contains(&q[0]) && (y0..=y1).contains(&q[1]) && lit(&p_w)) {
            continue;
        }
        let p_c = bench.r * p_w + bench.t;
        if let Some(px) = bench.project(&p_c).filter(|q| bench.in_image(*q))
            && let Some((_, a, t)) = band_at(&p_w)
        {
            let normal = unit_normal(t);
            samples.push(StripeSample {
                px,
                camera_mm: arr(&p_c),
                sheet_px_per_mm: a,
                normal,
                width_px: width_at(a, normal),
            });
        }
    }
    if samples.len() < 2 {
        return Err(bad(
            "the laser stripe misses the board's printed area".into()
        ));
    }
    let board_plane = WPlane::through(ow, -normal_w);
    let truth = LaserViewTruth {
        board_image: format!("laser_{k:02}_board.png"),
        stripe_image: format!("laser_{k:02}_stripe.png"),
        placement: *b,
        pose: pose_of(&surf.r, &surf.t),
        board_plane: bench.plane_truth(&board_plane),
        image_points: pts,
        stripe: samples,
    };
    Ok((truth, board, stripe))
}

pub(super) fn mirror_view(
    bench: &Bench,
    s: &CalibScene,
    m: &MirrorPlacement,
    name: String,
    k: usize,
) -> Result<(MirrorViewTruth, GrayImage), InternalError> {
    let idx = m.mirror.index();
    let side = bench.rig.sides[idx];
    let bad = |w: String| InternalError::Rig(format!("mirror target {k} ({:?}): {w}", m.mirror));
    let n_m = side.mirror.plane.n;
    let foot = V3::new(m.along_mm, side.sign * m.depth_mm, -m.depth_mm);
    // In-face direction (world X turned about the normal), plate direction away from
    // the face (the normal turned about the in-face direction by the tilt).
    let e1 = rot_deg(n_m, m.spin_deg) * V3::x();
    let e2 = rot_deg(e1, m.tilt_deg) * n_m;
    let mut ex = e1;
    // Printed side towards the camera: the target's +z (ex x e2) points away from it.
    if ex.cross(&e2).dot(&(foot - bench.rig.camera.centre)) < 0.0 {
        ex = -ex;
    }
    let ez = ex.cross(&e2);
    let rw = Matrix3::from_columns(&[ex, e2, ez]);
    let paper = paper_of(&s.mirror_target);
    let [x0, _, x1, _] = s.mirror_target.extent();
    // Paper's near edge (y = paper y0) at `gap` from the face, centred on the foot.
    let ow = foot + e2 * (m.gap_mm - paper[1]) - ex * (0.5 * (x0 + x1));
    let real = Surface {
        r: bench.r * rw,
        t: bench.r * ow + bench.t,
        paper,
        via: None,
    };
    let (l, o) = bench.mirror(idx);
    let d3 = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    let virt = Surface {
        r: l * real.r * d3,
        t: l * real.t + o,
        paper,
        via: Some(idx),
    };
    let surfaces = [real, virt];
    // Every dot: real in front of the face, seen directly; virtual through the face.
    let mut pairs = Vec::new();
    for p in s.mirror_target.points() {
        let pr = real.point(p);
        let pv = l * pr + o;
        if side.mirror.plane.signed_distance(&bench.to_world(&pr)) <= 0.0 {
            return Err(bad("the target reaches behind the face".into()));
        }
        let qr = bench.project(&pr).filter(|q| bench.in_image(*q));
        let qv = bench.project(&pv).filter(|q| bench.in_image(*q));
        let (Some(qr), Some(qv)) = (qr, qv) else {
            return Err(bad(
                "a dot or its mirror image lies outside the image".into()
            ));
        };
        // The dot's centre and a ring around it (0.45 pitch) must be seen whole.
        let ring = 0.45 * s.mirror_target.grid().2;
        let sees = |want: usize| {
            (0..=8).all(|a| {
                let ang = std::f64::consts::TAU * a as f64 / 8.0;
                let rr = if a == 8 { 0.0 } else { ring };
                let q = real.point([p[0] + rr * ang.cos(), p[1] + rr * ang.sin()]);
                let q = if want == 1 { l * q + o } else { q };
                bench
                    .first_hit(&(q / q.z), &surfaces, true)
                    .is_some_and(|(si, _)| si == want)
            })
        };
        if !sees(0) {
            return Err(bad("a dot is hidden from the camera (by the prism)".into()));
        }
        if !sees(1) {
            return Err(bad(
                "a dot's mirror image is not seen through the face (off the face, or behind the target)"
                    .into(),
            ));
        }
        pairs.push(PairTruth {
            real_mm: arr(&pr),
            virtual_mm: arr(&pv),
            real_px: qr,
            virtual_px: qv,
        });
    }
    let im = &s.imaging;
    let pattern = s.mirror_target;
    let img = bench.render(
        &surfaces,
        true,
        im,
        s.background,
        s.seed ^ ((k as u64 + 1) << 20),
        |_, p, j, light| {
            let q = pattern.blackness(p, j, im.blur_px);
            light + (im.black - light) * q
        },
    );
    let truth = MirrorViewTruth {
        image: name,
        placement: *m,
        real_pose: pose_of(&real.r, &real.t),
        virtual_pose: pose_of(&virt.r, &virt.t),
        pairs,
    };
    Ok((truth, img))
}
