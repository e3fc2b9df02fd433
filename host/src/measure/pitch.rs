//! The pitch (module doc of [`super::params`]): per profile the regression of the
//! apexes' axial positions on their tooth index, the teeth of both profiles indexed by
//! one pitch, the two profiles combined.

use super::robust::{Estimate, FLOOR_MM, inliers};
use crate::stats::median_of;

/// A profile's pitch regression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct RowPitch {
    pitch: f64,
    /// Residual standard deviation, mm (None with two points).
    s_res: Option<f64>,
    /// Residual degrees of freedom.
    dof: usize,
    /// Sum of squared index deviations.
    skk: f64,
    n: usize,
    rejected: usize,
}

impl RowPitch {
    pub(super) fn estimate(&self) -> Estimate {
        Estimate {
            value: self.pitch,
            uncertainty: self.s_res.map(|s| 2.0 * s / self.skk.sqrt()),
            n: self.n,
            rejected: self.rejected,
        }
    }
}

/// Least-squares fit of `a = a0 + P k`; returns (P, a0).
fn slope(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let km = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let am = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let skk: f64 = pts.iter().map(|p| (p.0 - km).powi(2)).sum();
    if skk <= 0.0 {
        return None;
    }
    let ska: f64 = pts.iter().map(|p| (p.0 - km) * (p.1 - am)).sum();
    let p = ska / skk;
    Some((p, am - p * km, skk))
}

/// Relative tolerance of `index_pitch`: a gap between adjacent apexes is an integer
/// number of pitches within this fraction of a pitch.
pub const INDEX_TOLERANCE: f64 = 0.15;

/// The pitch that indexes the teeth: the gaps between adjacent apexes of a profile
/// are whole numbers of pitches (a missing tooth leaves two). Of the candidates
/// `gap / k` (k = 1..=4) the one that makes the most gaps whole (within
/// [`INDEX_TOLERANCE`]) wins, the largest of equals (P/2 makes every gap whole
/// too); the result is the median of `gap / k` over the gaps it explains. A plain
/// median of the gaps is two pitches when most teeth of a short view are missing.
pub(super) fn index_pitch(gaps: &[f64]) -> Option<f64> {
    let multiple = |g: f64, c: f64| {
        let k = (g / c).round();
        (k >= 1.0 && (g / c - k).abs() <= INDEX_TOLERANCE).then_some(k)
    };
    let mut best: Option<(usize, f64)> = None;
    for &g in gaps.iter().filter(|g| **g > 0.0) {
        for k in 1..=4 {
            let c = g / f64::from(k);
            let n = gaps.iter().filter(|&&h| multiple(h, c).is_some()).count();
            if best.is_none_or(|(bn, bc)| n > bn || (n == bn && c > bc)) {
                best = Some((n, c));
            }
        }
    }
    let (_, c) = best?;
    let per: Vec<f64> = gaps
        .iter()
        .filter_map(|&g| multiple(g, c).map(|k| g / k))
        .collect();
    median_of(&per)
}

/// Pitch of one profile from its sorted axial apex positions, the teeth indexed by
/// `p0` ([`index_pitch`]); also the per-tooth pitch to the next apex.
pub(super) fn row_pitch(axial: &[f64], p0: f64) -> (Option<RowPitch>, Vec<Option<f64>>) {
    let mut per = vec![None; axial.len()];
    let diffs: Vec<f64> = axial.windows(2).map(|w| w[1] - w[0]).collect();
    if p0.is_nan() || p0 <= 0.0 || diffs.is_empty() {
        return (None, per);
    }
    let mut k = 0.0;
    let mut pts = vec![(0.0, axial[0])];
    for (i, d) in diffs.iter().enumerate() {
        let m = (d / p0).round().max(1.0);
        per[i] = Some(d / m);
        k += m;
        pts.push((k, axial[i + 1]));
    }
    let Some((p, a0, _)) = slope(&pts) else {
        return (None, per);
    };
    let res: Vec<f64> = pts.iter().map(|&(k, a)| a - a0 - p * k).collect();
    let keep = inliers(&res, FLOOR_MM);
    let kept: Vec<(f64, f64)> = pts
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect();
    let Some((p, a0, skk)) = slope(&kept) else {
        return (None, per);
    };
    let dof = kept.len().saturating_sub(2);
    let s_res = (dof > 0).then(|| {
        let ss: f64 = kept.iter().map(|&(k, a)| (a - a0 - p * k).powi(2)).sum();
        (ss / dof as f64).sqrt()
    });
    (
        Some(RowPitch {
            pitch: p,
            s_res,
            dof,
            skk,
            n: kept.len(),
            rejected: pts.len() - kept.len(),
        }),
        per,
    )
}

/// Both profiles' pitches combined (module doc).
pub(super) fn combine_pitch(rows: &[RowPitch]) -> Option<Estimate> {
    let skk: f64 = rows.iter().map(|r| r.skk).sum();
    if rows.is_empty() || skk <= 0.0 {
        return None;
    }
    let pitch = rows.iter().map(|r| r.skk * r.pitch).sum::<f64>() / skk;
    let dof: usize = rows.iter().map(|r| r.dof).sum();
    let uncertainty =
        (dof > 0 && rows.iter().all(|r| r.dof == 0 || r.s_res.is_some())).then(|| {
            let ss: f64 = rows
                .iter()
                .map(|r| r.s_res.unwrap_or(0.0).powi(2) * r.dof as f64)
                .sum();
            2.0 * (ss / dof as f64).sqrt() / skk.sqrt()
        });
    Some(Estimate {
        value: pitch,
        uncertainty,
        n: rows.iter().map(|r| r.n).sum(),
        rejected: rows.iter().map(|r| r.rejected).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_pitch_bridges_a_missing_tooth() {
        let a = [0.0, 2.54, 5.08, 10.16, 12.7];
        let gaps: Vec<f64> = a.windows(2).map(|w| w[1] - w[0]).collect();
        let (r, per) = row_pitch(&a, index_pitch(&gaps).unwrap());
        let r = r.unwrap();
        assert!((r.pitch - 2.54).abs() < 1e-12);
        assert_eq!(r.rejected, 0);
        assert!((per[2].unwrap() - 2.54).abs() < 1e-12);
        assert_eq!(per[4], None);
    }

    #[test]
    fn teeth_are_indexed_when_most_gaps_are_two_pitches() {
        // Sweep frame 26's upper profile: four of six gaps are two pitches.
        let a = [-10.16, -5.08, 0.0, 2.54, 5.08, 10.16];
        let gaps: Vec<f64> = a.windows(2).map(|w| w[1] - w[0]).collect();
        let p0 = index_pitch(&gaps).unwrap();
        assert!((p0 - 2.54).abs() < 1e-12, "{p0}");
        let (r, _) = row_pitch(&a, p0);
        assert!((r.unwrap().pitch - 2.54).abs() < 1e-12);
    }
}
