//! One side's profile analysed (module doc of [`super`]): least squares, arcs and
//! apexes, crest and root lines, the form fit's start, flank crossings, the pitch fit
//! over both sides, and the section off the axis ([`Section`]).

use super::*;

/// Least squares `y ≈ A x`: solution, covariance `s^2 (A^T A)^-1`, residual RMS.
pub(super) fn lsq(a: &DMatrix<f64>, y: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>, f64)> {
    let (n, p) = a.shape();
    if n < p {
        return None;
    }
    let ata = a.transpose() * a;
    let inv = ata.try_inverse()?;
    let x = &inv * a.transpose() * y;
    let res = y - a * &x;
    let rss = res.norm_squared();
    let dof = (n - p).max(1) as f64;
    let s2 = if n > p { rss / dof } else { 0.0 };
    Some((x, inv * s2, (rss / n as f64).sqrt()))
}

/// Circle through points (u, e): algebraic (Kasa) start, then Gauss-Newton on the
/// geometric distances. `(uc, ec, rho)`.
pub(super) fn fit_circle(pts: &[[f64; 2]]) -> Option<(f64, f64, f64)> {
    if pts.len() < 4 {
        return None;
    }
    // Centre the data for conditioning.
    let n = pts.len() as f64;
    let mu = pts.iter().map(|p| p[0]).sum::<f64>() / n;
    let me = pts.iter().map(|p| p[1]).sum::<f64>() / n;
    let mut a = DMatrix::zeros(pts.len(), 3);
    let mut y = DVector::zeros(pts.len());
    for (i, p) in pts.iter().enumerate() {
        let (x, z) = (p[0] - mu, p[1] - me);
        a[(i, 0)] = 2.0 * x;
        a[(i, 1)] = 2.0 * z;
        a[(i, 2)] = 1.0;
        y[i] = x * x + z * z;
    }
    let (s, _, _) = lsq(&a, &y)?;
    let (mut cx, mut cz) = (s[0], s[1]);
    let mut r = (s[2] + cx * cx + cz * cz).max(0.0).sqrt();
    for _ in 0..20 {
        let mut j = DMatrix::zeros(pts.len(), 3);
        let mut res = DVector::zeros(pts.len());
        for (i, p) in pts.iter().enumerate() {
            let (dx, dz) = (p[0] - mu - cx, p[1] - me - cz);
            let d = dx.hypot(dz);
            if d < 1e-12 {
                return None;
            }
            res[i] = r - d;
            j[(i, 0)] = -dx / d;
            j[(i, 1)] = -dz / d;
            j[(i, 2)] = -1.0;
        }
        // Solve J delta = res (minimising |d - r|).
        let (delta, _, _) = lsq(&j, &res)?;
        cx += delta[0];
        cz += delta[1];
        r += delta[2];
        if delta.norm() < 1e-12 {
            break;
        }
    }
    (r.is_finite() && r > 0.0).then_some((cx + mu, cz + me, r))
}

/// Kind of apex.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Kind {
    Crest,
    Root,
}

/// The points to keep: those within `outlier_mm` (or 5 robust sigmas) of the running
/// median of their neighbours' radii.
pub(super) fn clean(pts: &[[f64; 2]], outlier_mm: f64) -> Vec<bool> {
    const HALF: usize = 4;
    let n = pts.len();
    let dev: Vec<f64> = (0..n)
        .map(|i| {
            let lo = i.saturating_sub(HALF);
            let hi = (i + HALF + 1).min(n);
            let mut r: Vec<f64> = pts[lo..hi].iter().map(|p| p[1]).collect();
            pts[i][1] - median(&mut r)
        })
        .collect();
    let mut abs: Vec<f64> = dev.iter().map(|d| d.abs()).collect();
    let mad = median(&mut abs);
    let limit = outlier_mm.max(5.0 * 1.4826 * mad);
    dev.iter().map(|d| d.abs() <= limit).collect()
}

/// Apexes of one kind on a side profile (module doc). `slope`: the cone slope removed
/// before fitting the arcs.
pub(super) fn apexes(pts: &[[f64; 2]], slope: f64, kind: Kind, opt: &ProfileOptions) -> Vec<Apex> {
    let n = pts.len();
    // Detrended residual (least-squares line).
    let (su, sr) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0], a.1 + p[1]));
    let (mu, mr) = (su / n as f64, sr / n as f64);
    let (mut suu, mut sur) = (0.0, 0.0);
    for p in pts {
        suu += (p[0] - mu).powi(2);
        sur += (p[0] - mu) * (p[1] - mr);
    }
    let beta = if suu > 0.0 { sur / suu } else { 0.0 };
    let e: Vec<f64> = pts
        .iter()
        .map(|p| {
            let v = p[1] - mr - beta * (p[0] - mu);
            if kind == Kind::Crest { -v } else { v }
        })
        .collect();
    // Now the apexes are maxima of e for both kinds.
    let (lo, hi) = (percentile_of(&e, 0.02), percentile_of(&e, 0.98));
    let amp = hi - lo;
    if amp.is_nan() || amp <= 0.0 {
        return vec![];
    }
    let (enter, leave) = (hi - 0.3 * amp, hi - 0.45 * amp);
    let mut runs = Vec::new();
    let mut start: Option<usize> = None;
    for (i, &ei) in e.iter().enumerate() {
        match start {
            None if ei > enter => start = Some(i),
            Some(s) if ei < leave => {
                runs.push((s, i - 1));
                start = None;
            }
            _ => {}
        }
    }
    // A run still open at the end is truncated: dropped.
    let sign = if kind == Kind::Crest { -1.0 } else { 1.0 };
    // Sheared residual for the arcs: r - slope u, as apexes are maxima of sign * it.
    let es: Vec<f64> = pts.iter().map(|p| sign * (p[1] - slope * p[0])).collect();
    let mut out = Vec::new();
    for (s, t) in runs {
        if s == 0 || t + 1 >= n {
            continue;
        }
        // The run must be bounded by near neighbours (not cut by an occlusion gap).
        let gap = 0.5;
        if pts[s][0] - pts[s - 1][0] > gap || pts[t + 1][0] - pts[t][0] > gap {
            continue;
        }
        // The extreme: the best 3-point mean.
        let mut best = s;
        let mut best_v = f64::NEG_INFINITY;
        for i in s..=t {
            let a = es[i.saturating_sub(1).max(s)];
            let b = es[(i + 1).min(t)];
            let v = (a + es[i] + b) / 3.0;
            if v > best_v {
                best_v = v;
                best = i;
            }
        }
        let band = opt.arc_band * amp;
        let mut i0 = best;
        while i0 > s && es[i0 - 1] >= best_v - band {
            i0 -= 1;
        }
        let mut i1 = best;
        while i1 < t && es[i1 + 1] >= best_v - band {
            i1 += 1;
        }
        let arc: Vec<[f64; 2]> = (i0..=i1).map(|i| [pts[i][0], es[i]]).collect();
        if arc.len() < 6 {
            continue;
        }
        let Some((uc, ec, rho)) = fit_circle(&arc) else {
            continue;
        };

        // A maximum of es: the centre lies below the arc (ec < the points). The arc
        // must be whole: no gap (a shadow or an occlusion cuts arcs at the roots) and
        // about symmetric about its centre.
        let (ua, ub) = (arc[0][0], arc[arc.len() - 1][0]);
        let max_gap = arc
            .windows(2)
            .map(|w| w[1][0] - w[0][0])
            .fold(0.0, f64::max);
        let whole = uc > ua
            && uc < ub
            && rho > 0.02 * amp
            && rho < 3.0 * amp
            && ec < best_v
            && max_gap <= MAX_ARC_GAP_MM
            && ((uc - ua) - (ub - uc)).abs() <= 0.35 * (ub - ua);
        if !whole {
            continue;
        }
        let apex_es = ec + rho;
        out.push(Apex {
            u_mm: uc,
            r_mm: sign * apex_es + slope * uc,
            index: 0.0,
            arc_radius_mm: rho,
            points: arc.len(),
        });
    }
    out
}

/// Assigns thread indices (crests integer, roots half-integer) from a pitch estimate;
/// drops apexes that fit no index.
pub(super) fn index(crests: &mut Vec<Apex>, roots: &mut Vec<Apex>) -> Option<f64> {
    let mut diffs: Vec<f64> = Vec::new();
    for v in [&*crests, &*roots] {
        diffs.extend(v.windows(2).map(|w| w[1].u_mm - w[0].u_mm));
    }
    if diffs.len() < 2 {
        return None;
    }
    // Missing apexes make some gaps 2 P, 3 P: start from the lower quartile, then
    // the median of every gap divided by its multiple of it.
    let p1 = percentile_of(&diffs, 0.25);
    if p1.is_nan() || p1 <= 0.0 {
        return None;
    }
    let mut per: Vec<f64> = diffs
        .iter()
        .map(|d| d / (d / p1).round().max(1.0))
        .collect();
    let p0 = median(&mut per);
    if p0.is_nan() || p0 <= 0.0 {
        return None;
    }
    let u0 = crests.first()?.u_mm;
    let assign = |v: &mut Vec<Apex>, offset: f64| {
        v.retain_mut(|a| {
            let x = (a.u_mm - u0) / p0 - offset;
            let k = x.round();
            a.index = k + offset;
            (x - k).abs() < 0.25
        });
    };
    assign(crests, 0.0);
    assign(roots, 0.5);
    Some(p0)
}

/// The common-slope crest/root line fit of a side: `(slope, se, a_c, a_r, h, se_h,
/// rms)`; drops apexes off their line by more than 4 robust sigmas (and 5 um) once.
#[allow(clippy::type_complexity)]
pub(super) fn side_lines(
    crests: &mut Vec<Apex>,
    roots: &mut Vec<Apex>,
) -> Option<(f64, f64, f64, f64, f64, f64, f64)> {
    for pass in 0..2 {
        let n = crests.len() + roots.len();
        if crests.len() < 2 || roots.len() < 2 {
            return None;
        }
        let mut a = DMatrix::zeros(n, 3);
        let mut y = DVector::zeros(n);
        for (i, ap) in crests.iter().chain(roots.iter()).enumerate() {
            let is_crest = i < crests.len();
            a[(i, 0)] = if is_crest { 1.0 } else { 0.0 };
            a[(i, 1)] = if is_crest { 0.0 } else { 1.0 };
            a[(i, 2)] = ap.u_mm;
            y[i] = ap.r_mm;
        }
        let (x, cov, rms) = lsq(&a, &y)?;
        if pass == 0 {
            let res: Vec<f64> = (0..n).map(|i| y[i] - (a.row(i) * &x)[0]).collect();
            let mut abs: Vec<f64> = res.iter().map(|r| r.abs()).collect();
            let lim = (4.0 * 1.4826 * median(&mut abs)).max(0.005);
            if res.iter().all(|r| r.abs() <= lim) {
                // Nothing to drop: this is the fit.
            } else {
                let nc = crests.len();
                let mut i = 0;
                crests.retain(|_| {
                    let k = res[i].abs() <= lim;
                    i += 1;
                    k
                });
                let mut j = nc;
                roots.retain(|_| {
                    let k = res[j].abs() <= lim;
                    j += 1;
                    k
                });
                continue;
            }
        }
        let h = x[1] - x[0];
        let var_h = cov[(1, 1)] + cov[(0, 0)] - 2.0 * cov[(0, 1)];
        return Some((
            x[2],
            cov[(2, 2)].max(0.0).sqrt(),
            x[0],
            x[1],
            h,
            var_h.max(0.0).sqrt(),
            rms,
        ));
    }
    None
}

/// One side's analysis from its points `(u, r)` and, when the extractor's errors have
/// a direction in the image, each point's image metric ([`Metric`]) with the mm per px
/// of its residuals.
pub(super) fn analyse_side(
    face: Face,
    pts: Vec<[f64; 2]>,
    metric: Option<(Vec<Metric>, f64)>,
    slope: Option<f64>,
    opt: &ProfileOptions,
) -> Result<SideProfile, ProfileError> {
    let mut order: Vec<usize> = (0..pts.len()).collect();
    order.sort_by(|&i, &j| pts[i][0].total_cmp(&pts[j][0]));
    let sorted: Vec<[f64; 2]> = order.iter().map(|&i| pts[i]).collect();
    let keep = clean(&sorted, opt.outlier_mm);
    let outliers = keep.iter().filter(|k| !**k).count();
    let pts = kept(&sorted, &keep);
    // The form fit's points: only the gross outliers left out (ProfileOptions).
    let keep_form = clean(&sorted, opt.form_outlier_mm);
    let form_pts = kept(&sorted, &keep_form);
    let form_metric: Option<(Vec<Metric>, f64)> = metric.map(|(m, scale)| {
        let sorted: Vec<Metric> = order.iter().map(|&i| m[i]).collect();
        (kept(&sorted, &keep_form), scale)
    });
    if pts.len() < MIN_SIDE_POINTS {
        return Err(ProfileError::TooFewPoints {
            side: face.side(),
            got: pts.len(),
            need: MIN_SIDE_POINTS,
        });
    }
    let slope0 = slope.unwrap_or_else(|| {
        // Least-squares line of the whole profile: close enough to shear the arcs.
        let n = pts.len() as f64;
        let mu = pts.iter().map(|p| p[0]).sum::<f64>() / n;
        let mr = pts.iter().map(|p| p[1]).sum::<f64>() / n;
        let suu: f64 = pts.iter().map(|p| (p[0] - mu).powi(2)).sum();
        let sur: f64 = pts.iter().map(|p| (p[0] - mu) * (p[1] - mr)).sum();
        if suu > 0.0 { sur / suu } else { 0.0 }
    });
    let mut crests = apexes(&pts, slope0, Kind::Crest, opt);
    let mut roots = apexes(&pts, slope0, Kind::Root, opt);
    let too_few = |c: &Vec<Apex>, r: &Vec<Apex>| ProfileError::TooFewTeeth {
        side: face.side(),
        crests: c.len(),
        roots: r.len(),
    };
    if index(&mut crests, &mut roots).is_none() {
        return Err(too_few(&crests, &roots));
    }
    let Some((b, b_se, ac, ar, h, h_se, rms)) = side_lines(&mut crests, &mut roots) else {
        return Err(too_few(&crests, &roots));
    };
    let apex_lines = SideLines {
        slope: b,
        slope_se: b_se,
        crest_intercept_mm: ac,
        root_intercept_mm: ar,
        tooth_height_mm: h,
        tooth_height_se_mm: h_se,
        rms_mm: rms,
    };
    let form = form_start(&crests, &apex_lines).and_then(|start| {
        let metric = form_metric.as_ref().map(|(m, s)| (m.as_slice(), *s));
        fit_form(&form_pts, metric, start)
    });
    let lines = form.as_ref().map_or(apex_lines, |f| SideLines {
        slope: f.form.slope,
        slope_se: f.slope_se(),
        crest_intercept_mm: f.form.crest_intercept_mm,
        root_intercept_mm: f.form.root_intercept_mm(),
        tooth_height_mm: f.form.tooth_height_mm,
        tooth_height_se_mm: f.tooth_height_se(),
        rms_mm: f.rms_mm,
    });
    Ok(SideProfile {
        face,
        w_sign: 1.0,
        profile: pts,
        outliers,
        crests,
        roots,
        flanks: vec![],
        lines,
        apex_lines,
        form,
    })
}

/// The start of a side's form fit from its apexes: the crest bisectors' line
/// `u = u0 + P n`, the apex lines, the crest arcs' mean radius (which is `S_c` for
/// 60 deg flanks) and 60 deg flanks.
pub(super) fn form_start(crests: &[Apex], lines: &SideLines) -> Option<Form> {
    let n = crests.len();
    if n < 2 {
        return None;
    }
    let mut a = DMatrix::zeros(n, 2);
    let mut y = DVector::zeros(n);
    for (i, c) in crests.iter().enumerate() {
        a[(i, 0)] = 1.0;
        a[(i, 1)] = c.index;
        y[i] = c.u_mm;
    }
    let (x, _, _) = lsq(&a, &y)?;
    let rho = crests.iter().map(|c| c.arc_radius_mm).sum::<f64>() / n as f64;
    Some(Form {
        u0_mm: x[0],
        pitch_mm: x[1],
        crest_intercept_mm: lines.crest_intercept_mm,
        slope: lines.slope,
        tooth_height_mm: lines.tooth_height_mm,
        crest_trunc_mm: rho,
        flank_slope: 3f64.sqrt(),
    })
}

/// Part of a flank used for its pitch-line crossing: within this fraction of the
/// tooth height of the pitch line (0.3: the straight middle 60 % of an 8-round flank,
/// clear of the arcs).
pub const FLANK_BAND: f64 = 0.3;

/// The flank crossings of a side's pitch line, indexed with the pitch estimate `p0`
/// from the apexes (module doc).
pub(super) fn flank_crossings(s: &SideProfile, p0: f64) -> Vec<FlankCrossing> {
    let pts = &s.profile;
    let Some(c0) = s.crests.first() else {
        return vec![];
    };
    let mid = 0.5 * (s.lines.crest_intercept_mm + s.lines.root_intercept_mm);
    let band = FLANK_BAND * s.lines.tooth_height_mm;
    let d: Vec<f64> = pts
        .iter()
        .map(|p| p[1] - mid - s.lines.slope * p[0])
        .collect();
    let mut out: Vec<FlankCrossing> = Vec::new();
    for i in 0..pts.len().saturating_sub(1) {
        let rising = d[i] <= 0.0 && d[i + 1] > 0.0;
        let falling = d[i] > 0.0 && d[i + 1] <= 0.0;
        if !(rising || falling) {
            continue;
        }
        // Grow the flank both ways while inside the band and without a gap.
        let mut lo = i;
        while lo > 0 && d[lo - 1].abs() <= band && pts[lo][0] - pts[lo - 1][0] <= MAX_ARC_GAP_MM {
            lo -= 1;
        }
        let mut hi = i + 1;
        while hi + 1 < pts.len()
            && d[hi + 1].abs() <= band
            && pts[hi + 1][0] - pts[hi][0] <= MAX_ARC_GAP_MM
        {
            hi += 1;
        }
        // Whole: the points just outside leave the band (not a gap or the end).
        let closed = |j: Option<usize>, k: usize| {
            j.is_some_and(|j| {
                j < pts.len()
                    && d[j].abs() > band
                    && (pts[j][0] - pts[k][0]).abs() <= MAX_ARC_GAP_MM
            })
        };
        if !closed(lo.checked_sub(1), lo) || !closed(Some(hi + 1), hi) || hi - lo + 1 < 6 {
            continue;
        }
        let n = hi - lo + 1;
        let mut a = DMatrix::zeros(n, 2);
        let mut y = DVector::zeros(n);
        for (row, j) in (lo..=hi).enumerate() {
            a[(row, 0)] = 1.0;
            a[(row, 1)] = pts[j][0] - pts[i][0];
            y[row] = d[j];
        }
        let Some((x, _, _)) = lsq(&a, &y) else {
            continue;
        };
        let beta = x[1];
        if beta.is_nan() || beta.abs() <= 0.5 || (beta > 0.0) != rising {
            continue;
        }
        let u = pts[i][0] - x[0] / beta;
        let off = if rising { 0.25 } else { 0.75 };
        let k = (u - c0.u_mm) / p0 - off;
        if (k - k.round()).abs() > 0.2 {
            continue;
        }
        let index = k.round() + off;
        if out.iter().any(|f| f.index == index) {
            continue;
        }
        out.push(FlankCrossing {
            u_mm: u,
            index,
            rising,
            points: n,
        });
    }
    out
}

/// The pitch fit over both sides, apexes and (`with_flanks`) flank crossings, each
/// kind of feature and side with its own intercept: `(P, se, rms)`.
pub(super) fn pitch_fit(sides: &[SideProfile; 2], with_flanks: bool) -> Option<(f64, f64, f64)> {
    let mut rows = Vec::new();
    for (si, s) in sides.iter().enumerate() {
        for (ki, list) in [&s.crests, &s.roots].into_iter().enumerate() {
            for a in list {
                rows.push((4 * si + ki, a.index, a.u_mm));
            }
        }
        if with_flanks {
            for f in &s.flanks {
                rows.push((4 * si + 2 + usize::from(f.rising), f.index, f.u_mm));
            }
        }
    }
    // Only the groups present get a column.
    let mut groups: Vec<usize> = rows.iter().map(|r| r.0).collect();
    groups.sort_unstable();
    groups.dedup();
    let n = rows.len();
    let p = groups.len() + 1;
    let mut a = DMatrix::zeros(n, p);
    let mut y = DVector::zeros(n);
    for (i, &(g, k, u)) in rows.iter().enumerate() {
        let col = groups.iter().position(|&x| x == g)?;
        a[(i, col)] = 1.0;
        a[(i, p - 1)] = k;
        y[i] = u;
    }
    let (x, cov, rms) = lsq(&a, &y)?;
    Some((x[p - 1], cov[(p - 1, p - 1)].max(0.0).sqrt(), rms))
}

/// The laser plane's section of the helicoid, when it misses the thread's axis by
/// `e` (the clamp's error; seed 5.1 takes it as 0). The plane then meets the surface
/// of true radius `rho` at the in-plane distance `r = sqrt(rho^2 - e^2)` from the
/// plane's line nearest the axis (the axis the profile finds), `asin(e / rho)` round
/// the circumference from the axial plane, on opposite sides in opposite senses; on
/// the helicoid that moves each side's profile along the axis by `P asin(e / rho) /
/// (2 pi)`, one side forwards and the other back, so the sides' relative phase,
/// `P / 2` in the axial section (either hand), is off by `Delta = ± P asin(e / rho_p)
/// / pi` at the pitch radius. The pitch of the two sides together does not see it
/// (the sides' shifts change along the cone in opposite senses), but the radii do:
/// tooth height and taper read long by about `e^2 / (2 rho^2)` of themselves (+2.0 um
/// and +0.09 mm/m at e = 2 mm on the 2-7/8 in coupling; hil-sim `--axis-offset-mm`).
///
/// Measured: `Delta` from each side's apexes (`u - P index`, averaged), `|e| = rho_p
/// sin(pi |Delta| / P)` with `rho_p = sqrt(r_p^2 + e^2)`. Taken off: each point
/// `(u, r)` goes to `rho = sqrt(r^2 + e^2)`, moved along the axis by `± (Delta / 2)
/// asin(e / rho) / asin(e / rho_p)` so that the sides' phase becomes `P / 2` (the sign
/// needs neither the hand nor which way `e` points), and its radius given the cone's
/// change over that move (the form moves along the cone, the cone does not). A phase
/// error of the sides of 3 um reads as e = 0.1 mm, whose mapping changes the radii by
/// 0.01 um.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Section {
    /// `Delta` (mm).
    delta_mm: f64,
    /// `|e|` (mm).
    pub(super) e_mm: f64,
    /// Its standard error (mm).
    pub(super) e_se_mm: f64,
    /// `rho_p` (mm).
    rho_p_mm: f64,
    /// Each side's cone slope `dr/du`.
    slopes: [f64; 2],
}

impl Section {
    /// From the sides' apexes and the pitch `p` (mm); `None` with fewer than two
    /// apexes on a side.
    pub(super) fn of(sides: &[SideProfile; 2], p: f64) -> Option<Section> {
        let phase = |s: &SideProfile| -> Option<(f64, f64)> {
            let v: Vec<f64> = s
                .crests
                .iter()
                .chain(&s.roots)
                .map(|a| a.u_mm - p * a.index)
                .collect();
            if v.len() < 2 {
                return None;
            }
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
            Some((mean, var / n))
        };
        let (l, r) = (phase(&sides[0])?, phase(&sides[1])?);
        let d = r.0 - l.0 - 0.5 * p;
        let delta = d - p * (d / p).round();
        let r_p = 0.5
            * sides
                .iter()
                .map(|s| s.lines.crest_intercept_mm + s.lines.root_intercept_mm)
                .sum::<f64>()
            / 2.0;
        let angle = std::f64::consts::PI * delta.abs() / p;
        let mut rho_p = r_p;
        let mut e = 0.0;
        for _ in 0..4 {
            e = rho_p * angle.sin();
            rho_p = r_p.hypot(e);
        }
        let e_se = rho_p * angle.cos() * std::f64::consts::PI / p * (l.1 + r.1).sqrt();
        (e.is_finite() && rho_p > 0.0).then_some(Section {
            delta_mm: delta,
            e_mm: e,
            e_se_mm: e_se,
            rho_p_mm: rho_p,
            slopes: [sides[0].lines.slope, sides[1].lines.slope],
        })
    }

    /// Side `k`'s point `[u, r]` in the plane mapped to the axial section.
    pub(super) fn axial_point(&self, k: usize, [u, r]: [f64; 2]) -> [f64; 2] {
        let rho = r.hypot(self.e_mm);
        let ratio = if self.e_mm > 1e-9 {
            (self.e_mm / rho).asin() / (self.e_mm / self.rho_p_mm).asin()
        } else {
            self.rho_p_mm / rho
        };
        let sign = if k == 0 { 1.0 } else { -1.0 };
        let du = sign * 0.5 * self.delta_mm * ratio;
        [u + du, rho + self.slopes[k.min(1)] * du]
    }
}
