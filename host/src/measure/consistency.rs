//! Internal consistency of a frame's features before they are measured (issue 18
//! item 10): the host does not trust a device's features because their frame's CRC
//! was valid. A fake or faulty device sending one changed byte gave a pitch of
//! 0.1058 mm "+- 0.00 um" and a pitch-diameter FAIL; what cannot be a thread is refused
//! here with a typed reason (exit 3).
//!
//! ```text
//! Vision (1/256 px) + frame size ─► check ─► Ok ─► mapping, thread parameters
//!                                      └──► Inconsistent (which check, which feature)
//! ```
//!
//! Checks, all in frame pixels (no calibration needed):
//! 1. teeth come with an axis; each tooth names two distinct, existing lines, a left
//!    and a right flank of its own profile;
//! 2. every line's moments are those of real points (at least 2 points, non-negative
//!    variances, `sxy^2 <= sxx syy`), its centroid and ends lie inside the frame
//!    ([`FRAME_MARGIN_PX`]; the ends also [`ENDS_OVERSHOOT`]), its ends are symmetric about the centroid and along its
//!    principal direction ([`ENDS_TOL_PX`], [`ENDS_TOL_DEG`]);
//! 3. a line's direction agrees with its class: it crosses the axis at
//!    [`MIN_FLANK_AXIS_DEG`]..=[`MAX_FLANK_AXIS_DEG`], and leans the way a left (right)
//!    flank of its profile leans;
//! 4. each apex lies on both its flank lines ([`APEX_TOL_PX`]) and within the frame
//!    grown by [`APEX_MARGIN`]; crest and root points lie inside the frame;
//! 5. apex spacing against the pitch: along the axis, adjacent apexes of a profile are
//!    a whole number of pitches apart (the median spacing, teeth may be missing) to
//!    within [`SPACING_TOL`] of a pitch, and the two profiles' pitches agree to
//!    [`PROFILE_PITCH_TOL`].

use threadcam_protocol::{Axis, FlankLine, Hand, Point, Side, Vision};

/// How far outside the frame a line's centroid or end, a crest or a root point may
/// lie, px (sub-pixel positions of border pixels, rounding).
pub const FRAME_MARGIN_PX: f64 = 2.0;
/// How far outside the frame an apex (the flank lines' intersection, which may lie
/// beyond a truncated crest) may lie, as a fraction of the frame's larger side.
pub const APEX_MARGIN: f64 = 0.25;
/// Largest distance of an apex from either of its flank lines, px.
pub const APEX_TOL_PX: f64 = 2.0;
/// How far a line's end may lie beyond its farthest point, as a fraction of the ends'
/// half-length (the bound for any spread of points; see `check`).
pub const ENDS_OVERSHOOT: f64 = 0.5;
/// Largest distance of a line's ends' midpoint from its centroid, px.
pub const ENDS_TOL_PX: f64 = 2.0;
/// Largest angle between a line's ends and its principal direction, deg (lines
/// shorter than [`MIN_ENDS_LENGTH_PX`] are not tested).
pub const ENDS_TOL_DEG: f64 = 5.0;
/// Shortest line whose ends' direction is tested, px.
pub const MIN_ENDS_LENGTH_PX: f64 = 6.0;
/// Smallest angle of a flank line from the axis, deg.
pub const MIN_FLANK_AXIS_DEG: f64 = 5.0;
/// Largest angle of a flank line from the axis, deg (a flank perpendicular to the
/// axis has no lean to check; buttress load flanks reach 87 deg).
pub const MAX_FLANK_AXIS_DEG: f64 = 89.0;
/// A lean is checked only below this angle from the axis, deg (closer to the radial
/// direction the sign of `sxy` is noise).
pub const LEAN_CHECKED_BELOW_DEG: f64 = 85.0;
/// Largest departure of an apex spacing from a whole number of pitches, in pitches.
pub const SPACING_TOL: f64 = 0.2;
/// Largest relative difference of the two profiles' pitches.
pub const PROFILE_PITCH_TOL: f64 = 0.1;
/// Smallest pitch, px (the 7 x 7 DEDO kernels see no finer thread).
pub const MIN_PITCH_PX: f64 = 4.0;

/// Why a frame's features cannot be a thread.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Inconsistent {
    /// Teeth without an axis direction.
    #[error("{teeth} teeth but no axis direction")]
    NoAxis {
        /// Teeth reported.
        teeth: usize,
    },
    /// A tooth names a line that does not exist, or one line twice.
    #[error("tooth {tooth} names lines {left} and {right} of {lines}")]
    BadIndex {
        /// The tooth.
        tooth: usize,
        /// Its left flank index.
        left: u8,
        /// Its right flank index.
        right: u8,
        /// Lines reported.
        lines: usize,
    },
    /// A tooth's flank line is of another class (hand or profile).
    #[error(
        "tooth {tooth}: line {line} is a {got_side:?} {got_hand:?} flank, the tooth needs a {side:?} {hand:?} one"
    )]
    WrongClass {
        /// The tooth.
        tooth: usize,
        /// The line.
        line: usize,
        /// The line's profile.
        got_side: Side,
        /// The line's hand.
        got_hand: Hand,
        /// The profile needed.
        side: Side,
        /// The hand needed.
        hand: Hand,
    },
    /// A line's moments are not those of any set of points.
    #[error(
        "line {line}: moments of no point set ({points} points, sxx {sxx}, sxy {sxy}, syy {syy})"
    )]
    Moments {
        /// The line.
        line: usize,
        /// Its points.
        points: u32,
        /// Moments, 1/65536 px^2.
        sxx: i64,
        /// Moments, 1/65536 px^2.
        sxy: i64,
        /// Moments, 1/65536 px^2.
        syy: i64,
    },
    /// A point lies outside the frame.
    #[error("{what} {index} at ({x:.1}, {y:.1}) px lies outside the {width}x{height} frame")]
    Outside {
        /// What: "line centroid", "line end", "apex", "crest", "root".
        what: &'static str,
        /// Index of the line or tooth.
        index: usize,
        /// x, px.
        x: f64,
        /// y, px.
        y: f64,
        /// Frame width, px.
        width: u32,
        /// Frame height, px.
        height: u32,
    },
    /// A line's ends do not belong to its moments.
    #[error("line {line}: its ends are not about its centroid along its direction ({detail})")]
    Ends {
        /// The line.
        line: usize,
        /// What is off.
        detail: String,
    },
    /// A line's direction contradicts its class.
    #[error("line {line} ({side:?} {hand:?} flank): {detail}")]
    Direction {
        /// The line.
        line: usize,
        /// Its profile.
        side: Side,
        /// Its hand.
        hand: Hand,
        /// What is off.
        detail: String,
    },
    /// An apex is not where its flank lines cross.
    #[error("tooth {tooth}: apex {dist_px:.1} px from its flank lines (at most {APEX_TOL_PX} px)")]
    ApexOffLines {
        /// The tooth.
        tooth: usize,
        /// Its larger distance from the two lines, px.
        dist_px: f64,
    },
    /// Adjacent apexes are not a whole number of pitches apart.
    #[error(
        "{side:?} profile: apexes of teeth {tooth} and {next} are {spacing_px:.2} px apart, {pitches:.2} pitches of {pitch_px:.2} px (a whole number +- {SPACING_TOL} expected)"
    )]
    Spacing {
        /// The profile.
        side: Side,
        /// The first tooth.
        tooth: usize,
        /// The next tooth along the axis.
        next: usize,
        /// Their spacing along the axis, px.
        spacing_px: f64,
        /// The profile's pitch (median spacing), px.
        pitch_px: f64,
        /// The spacing in pitches.
        pitches: f64,
    },
    /// A pitch below what the pipeline can resolve.
    #[error(
        "{side:?} profile: pitch {pitch_px:.2} px, below the {MIN_PITCH_PX} px the kernels resolve"
    )]
    PitchTooSmall {
        /// The profile.
        side: Side,
        /// Its pitch, px.
        pitch_px: f64,
    },
    /// The two profiles of one rod have different pitches.
    #[error("the profiles' pitches differ: upper {upper_px:.2} px, lower {lower_px:.2} px")]
    ProfilesDisagree {
        /// Upper profile pitch, px.
        upper_px: f64,
        /// Lower profile pitch, px.
        lower_px: f64,
    },
}

fn px(p: &Point) -> (f64, f64) {
    (f64::from(p.x_q8) / 256.0, f64::from(p.y_q8) / 256.0)
}

/// A line's centroid (px) and unit principal direction.
fn principal(l: &FlankLine) -> ((f64, f64), (f64, f64)) {
    let (sxx, sxy, syy) = (l.sxx_q16 as f64, l.sxy_q16 as f64, l.syy_q16 as f64);
    let th = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    (px(&l.centroid), (th.cos(), th.sin()))
}

/// Distance of `p` from the line through `c` along unit `d`.
fn dist(p: (f64, f64), c: (f64, f64), d: (f64, f64)) -> f64 {
    ((p.0 - c.0) * d.1 - (p.1 - c.1) * d.0).abs()
}

/// Checks a frame's features (module doc); `width` x `height` is the frame, px.
pub fn check(v: &Vision, width: u32, height: u32) -> Result<(), Inconsistent> {
    let (w, h) = (f64::from(width), f64::from(height));
    let inside = |what: &'static str, index: usize, p: (f64, f64), margin: f64| {
        let m = margin;
        if p.0 >= -m && p.0 <= w - 1.0 + m && p.1 >= -m && p.1 <= h - 1.0 + m {
            Ok(())
        } else {
            Err(Inconsistent::Outside {
                what,
                index,
                x: p.0,
                y: p.1,
                width,
                height,
            })
        }
    };
    let Some(axis) = v.axis else {
        return if v.teeth.is_empty() {
            Ok(())
        } else {
            Err(Inconsistent::NoAxis {
                teeth: v.teeth.len(),
            })
        };
    };
    // Unit axis direction in the image, and the sign of sxy a left flank of the upper
    // profile has (module doc of `threadcam_protocol::features`: horizontal axis +x,
    // upper profile at the top, teeth pointing up, a left flank rising along +x:
    // dy/dx < 0; the vertical axis points up, the upper profile is the left one: the
    // picture turned by 90 deg, which flips the sign).
    let (axis_dir, upper_left_sign) = match axis {
        Axis::Horizontal => ((1.0, 0.0), -1.0),
        Axis::Vertical => ((0.0, -1.0), 1.0),
    };
    for (i, l) in v.lines.iter().enumerate() {
        let (sxx, sxy, syy) = (l.sxx_q16, l.sxy_q16, l.syy_q16);
        let cs = (sxy as f64).powi(2) <= (sxx as f64) * (syy as f64) * (1.0 + 1e-9) + 1.0;
        if l.points < 2 || sxx < 0 || syy < 0 || !cs || sxx + syy == 0 {
            return Err(Inconsistent::Moments {
                line: i,
                points: l.points,
                sxx,
                sxy,
                syy,
            });
        }
        let (c, d) = principal(l);
        inside("line centroid", i, c, FRAME_MARGIN_PX)?;
        let (e0, e1) = (px(&l.ends[0]), px(&l.ends[1]));
        // The ends are `centroid +- sqrt(3 l1)`, exact for evenly spread points only.
        // Points within [a, b] along the line with centroid c have l1 <= (c - a)(b - c)
        // (Bhatia-Davis), so an end overshoots the farthest point by at most half the
        // ends' half-length: a flank united from fragments with a gap, cut by the
        // frame border, has its end outside the frame (sweep frame 26: 52 px).
        let overshoot = ENDS_OVERSHOOT * 0.5 * (e1.0 - e0.0).hypot(e1.1 - e0.1);
        inside("line end", i, e0, FRAME_MARGIN_PX + overshoot)?;
        inside("line end", i, e1, FRAME_MARGIN_PX + overshoot)?;
        let mid = (0.5 * (e0.0 + e1.0), 0.5 * (e0.1 + e1.1));
        let off = (mid.0 - c.0).hypot(mid.1 - c.1);
        if off > ENDS_TOL_PX {
            return Err(Inconsistent::Ends {
                line: i,
                detail: format!("their midpoint is {off:.1} px from the centroid"),
            });
        }
        let len = (e1.0 - e0.0).hypot(e1.1 - e0.1);
        if len >= MIN_ENDS_LENGTH_PX {
            let across = (((e1.0 - e0.0) * d.1 - (e1.1 - e0.1) * d.0) / len)
                .abs()
                .asin()
                .to_degrees();
            if across > ENDS_TOL_DEG {
                return Err(Inconsistent::Ends {
                    line: i,
                    detail: format!("{across:.1} deg off the principal direction"),
                });
            }
        }
        // Angle from the axis and the lean.
        let along = (d.0 * axis_dir.0 + d.1 * axis_dir.1).abs().clamp(0.0, 1.0);
        let angle = along.acos().to_degrees();
        if !(MIN_FLANK_AXIS_DEG..=MAX_FLANK_AXIS_DEG).contains(&angle) {
            return Err(Inconsistent::Direction {
                line: i,
                side: l.side,
                hand: l.hand,
                detail: format!(
                    "{angle:.1} deg from the axis, a flank is {MIN_FLANK_AXIS_DEG}..{MAX_FLANK_AXIS_DEG}"
                ),
            });
        }
        let side_sign = if l.side == Side::Upper { 1.0 } else { -1.0 };
        let hand_sign = if l.hand == Hand::Left { 1.0 } else { -1.0 };
        let expected = upper_left_sign * side_sign * hand_sign;
        if angle < LEAN_CHECKED_BELOW_DEG && (sxy as f64) * expected < 0.0 {
            return Err(Inconsistent::Direction {
                line: i,
                side: l.side,
                hand: l.hand,
                detail: "it leans the other way (the other hand's direction)".into(),
            });
        }
    }
    let apex_margin = APEX_MARGIN * w.max(h);
    for (t, tooth) in v.teeth.iter().enumerate() {
        let (li, ri) = (usize::from(tooth.left), usize::from(tooth.right));
        let bad_index = || Inconsistent::BadIndex {
            tooth: t,
            left: tooth.left,
            right: tooth.right,
            lines: v.lines.len(),
        };
        if li == ri {
            return Err(bad_index());
        }
        let (Some(left), Some(right)) = (v.lines.get(li), v.lines.get(ri)) else {
            return Err(bad_index());
        };
        for (idx, line, hand) in [(li, left, Hand::Left), (ri, right, Hand::Right)] {
            if line.side != tooth.side || line.hand != hand {
                return Err(Inconsistent::WrongClass {
                    tooth: t,
                    line: idx,
                    got_side: line.side,
                    got_hand: line.hand,
                    side: tooth.side,
                    hand,
                });
            }
        }
        let apex = px(&tooth.apex);
        inside("apex", t, apex, apex_margin)?;
        if let Some(c) = &tooth.crest {
            inside("crest", t, px(c), FRAME_MARGIN_PX)?;
        }
        if let Some(r) = &tooth.root {
            inside("root", t, px(r), FRAME_MARGIN_PX)?;
        }
        let (cl, dl) = principal(left);
        let (cr, dr) = principal(right);
        let off = dist(apex, cl, dl).max(dist(apex, cr, dr));
        if off.is_nan() || off > APEX_TOL_PX {
            return Err(Inconsistent::ApexOffLines {
                tooth: t,
                dist_px: off,
            });
        }
    }
    // Apex spacing along the axis, per profile.
    let mut pitch = [None, None];
    for (k, side) in [Side::Upper, Side::Lower].into_iter().enumerate() {
        let mut a: Vec<(f64, usize)> = v
            .teeth
            .iter()
            .enumerate()
            .filter(|(_, t)| t.side == side)
            .map(|(i, t)| {
                let p = px(&t.apex);
                (p.0 * axis_dir.0 + p.1 * axis_dir.1, i)
            })
            .collect();
        if a.len() < 2 {
            continue;
        }
        a.sort_by(|x, y| x.0.total_cmp(&y.0));
        let gaps: Vec<f64> = a.windows(2).map(|p| p[1].0 - p[0].0).collect();
        let mut sorted = gaps.clone();
        sorted.sort_by(f64::total_cmp);
        // The smallest-half median: missing teeth make wide gaps, never narrow ones.
        let p = sorted[(sorted.len() - 1) / 2];
        if p.is_nan() || p < MIN_PITCH_PX {
            return Err(Inconsistent::PitchTooSmall { side, pitch_px: p });
        }
        for (j, g) in gaps.iter().enumerate() {
            let n = *g / p;
            if n.round() < 1.0 || (n - n.round()).abs() > SPACING_TOL {
                return Err(Inconsistent::Spacing {
                    side,
                    tooth: a[j].1,
                    next: a[j + 1].1,
                    spacing_px: *g,
                    pitch_px: p,
                    pitches: n,
                });
            }
        }
        pitch[k] = Some(p);
    }
    if let [Some(u), Some(l)] = pitch
        && (u - l).abs() > PROFILE_PITCH_TOL * u.max(l)
    {
        return Err(Inconsistent::ProfilesDisagree {
            upper_px: u,
            lower_px: l,
        });
    }
    Ok(())
}
