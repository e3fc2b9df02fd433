//! Contamination the seed's method fights (seed 000, Sec. 1 item (3), Sec. 3.3-3.6,
//! Fig. 16/20): electrostatic dust and iron filings stuck to flanks and crests, oil
//! films straddling flanks, and particles in the background.
//!
//! Every contaminant is a *capsule* in the world plane (a segment `a -> b` dilated by
//! `radius_mm`; a disc when `a == b`) with an opacity (the fraction of backlight it
//! blocks) and an optional extra blur (defocus). Its transmittance is
//! `1 - opacity * Phi(-d / sigma_c)`, `d` the signed pixel distance to the capsule,
//! `sigma_c = sqrt(blur^2 + extra^2)`; it multiplies the rod's transmittance.
//!
//! * **Dust** (opaque discs, radius `dust_size_mm`) and **iron filings** (thin
//!   opaque slivers, `filing_fraction` of the dust count) sit on a crest or a flank
//!   of a random tooth, partly sticking out of the silhouette.
//! * **Oil films** (opacity = attenuation, e.g. 0.5-0.7) are capsules whose axis lies
//!   on a flank line: they straddle the flank, and their outer border runs parallel to
//!   the flank at `thickness` from it (DESIGN.md: "passes every area and angle
//!   filter"; only the grey level tells it from the flank).
//! * **Particles** are discs or short slivers in the background, clear of the rod,
//!   partly transparent and possibly defocused.
//!
//! Placement is seeded: a ChaCha8 generator seeded from the scene seed, so the same
//! scene always gives the same contamination.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::geometry::V2;
use super::lens::CameraMap;
use super::profile::{Profile, ProfileSide, ToothGeom};
use super::{Scene, SceneError};

/// How much contamination to scatter, and how big. Counts are exact; sizes are drawn
/// uniformly from the `[min, max]` ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Contamination {
    /// Number of dust grains and iron filings on crests and flanks. Default 0.
    pub dust: u32,
    /// Number of oil films on flanks. Default 0.
    pub oil: u32,
    /// Number of particles in the background. Default 0.
    pub particles: u32,
    /// Fraction of `dust` that are iron filings (slivers). Default 0.4.
    pub filing_fraction: f64,
    /// Dust grain radius range (mm). Default 0.01-0.05 (about 1-4 px).
    pub dust_size_mm: [f64; 2],
    /// Iron filing length range (mm); their radius is 0.004-0.012 mm. Default 0.05-0.30.
    pub filing_length_mm: [f64; 2],
    /// Fraction of the backlight an oil film absorbs. Default 0.5-0.7.
    pub oil_attenuation: [f64; 2],
    /// Oil film thickness beyond the flank (mm). Default 0.015-0.06 (about 1-5 px).
    pub oil_thickness_mm: [f64; 2],
    /// Oil film length as a fraction of the straight flank length. Default 0.3-0.9.
    pub oil_length_fraction: [f64; 2],
    /// Background particle radius range (mm). Default 0.01-0.08.
    pub particle_size_mm: [f64; 2],
    /// Background particle opacity range. Default 0.5-1.0.
    pub particle_opacity: [f64; 2],
    /// Background particle extra blur range (px, defocus). Default 0-3.
    pub particle_blur_px: [f64; 2],
}

impl Default for Contamination {
    fn default() -> Self {
        Self {
            dust: 0,
            oil: 0,
            particles: 0,
            filing_fraction: 0.4,
            dust_size_mm: [0.01, 0.05],
            filing_length_mm: [0.05, 0.30],
            oil_attenuation: [0.5, 0.7],
            oil_thickness_mm: [0.015, 0.06],
            oil_length_fraction: [0.3, 0.9],
            particle_size_mm: [0.01, 0.08],
            particle_opacity: [0.5, 1.0],
            particle_blur_px: [0.0, 3.0],
        }
    }
}

/// Most contaminants of each kind per frame.
pub const MAX_PER_KIND: u32 = 10_000;

impl Contamination {
    /// No contamination (the default).
    pub fn none() -> Self {
        Self::default()
    }
    /// Check ranges.
    pub fn validate(&self) -> Result<(), SceneError> {
        let bad = |w: &str| Err(SceneError::Contamination(w.to_string()));
        if self.dust > MAX_PER_KIND || self.oil > MAX_PER_KIND || self.particles > MAX_PER_KIND {
            return bad("at most 10000 contaminants of each kind");
        }
        if !(0.0..=1.0).contains(&self.filing_fraction) {
            return bad("filing fraction must be within 0..=1");
        }
        let ranges = [
            ("dust size", self.dust_size_mm, 0.0, 5.0),
            ("filing length", self.filing_length_mm, 0.0, 5.0),
            ("oil attenuation", self.oil_attenuation, 0.0, 1.0),
            ("oil thickness", self.oil_thickness_mm, 0.0, 5.0),
            ("oil length fraction", self.oil_length_fraction, 0.0, 1.0),
            ("particle size", self.particle_size_mm, 0.0, 5.0),
            ("particle opacity", self.particle_opacity, 0.0, 1.0),
            ("particle blur", self.particle_blur_px, 0.0, 50.0),
        ];
        for (name, [lo, hi], min, max) in ranges {
            if !(lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max) {
                return Err(SceneError::Contamination(format!(
                    "{name} range must satisfy {min} <= min <= max <= {max}"
                )));
            }
        }
        Ok(())
    }
}

/// Kind of a contaminant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContaminantKind {
    /// An opaque grain on a crest or flank.
    Dust,
    /// An opaque sliver on a crest or flank.
    Filing,
    /// A semi-transparent film straddling a flank.
    Oil,
    /// A particle in the background.
    Particle,
}

/// Which surface of a tooth a contaminant sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surface {
    /// The crest flat.
    Crest,
    /// The left (-x facing) flank.
    LeftFlank,
    /// The right (+x facing) flank.
    RightFlank,
}

/// One placed contaminant (a capsule in the world plane), as recorded in the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Contaminant {
    /// What it is.
    pub kind: ContaminantKind,
    /// Capsule axis start (mm).
    pub a_mm: [f64; 2],
    /// Capsule axis end (mm).
    pub b_mm: [f64; 2],
    /// Capsule radius (mm).
    pub radius_mm: f64,
    /// Fraction of the backlight blocked, 0..=1.
    pub opacity: f64,
    /// Extra blur (px) on top of the camera blur.
    pub extra_blur_px: f64,
    /// Capsule axis start (px).
    pub a_px: [f64; 2],
    /// Capsule axis end (px).
    pub b_px: [f64; 2],
    /// The tooth it sits on, `(profile, index)`, if any.
    pub tooth: Option<(ProfileSide, i64)>,
    /// The surface it sits on, if any.
    pub surface: Option<Surface>,
}

impl Contaminant {
    /// Capsule axis start (mm).
    pub fn a(&self) -> V2 {
        V2::new(self.a_mm[0], self.a_mm[1])
    }
    /// Capsule axis end (mm).
    pub fn b(&self) -> V2 {
        V2::new(self.b_mm[0], self.b_mm[1])
    }
}

fn uni(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Seed salt for the contamination generator.
const CONTAMINATION_SALT: u64 = 0x636F_6E74_616D_696E;

/// Outward unit normal of the outline segment `s0 -> s1`.
fn outward(pr: &Profile, s0: V2, s1: V2) -> V2 {
    let n = (s1 - s0).unit().perp();
    let m = (s0 + s1) * 0.5;
    let e = 1e-4;
    if pr.contains(m + n * e) { -n } else { n }
}

/// Place the contamination of `scene` on the given teeth.
pub(crate) fn place(
    scene: &Scene,
    pr: &Profile,
    h: &CameraMap,
    teeth: &[(ProfileSide, i64, ToothGeom, bool)],
) -> Result<Vec<Contaminant>, SceneError> {
    let cfg = &scene.contamination;
    let mut rng = ChaCha8Rng::seed_from_u64(scene.seed ^ CONTAMINATION_SALT);
    let mut out = Vec::new();
    let complete: Vec<_> = teeth.iter().filter(|t| t.3).collect();
    let pool: Vec<_> = if complete.is_empty() {
        teeth.iter().collect()
    } else {
        complete
    };
    let mk = |kind, a: V2, b: V2, radius_mm, opacity, extra_blur_px, tooth, surface| Contaminant {
        kind,
        a_mm: a.arr(),
        b_mm: b.arr(),
        radius_mm,
        opacity,
        extra_blur_px,
        a_px: h.to_pixel(a).arr(),
        b_px: h.to_pixel(b).arr(),
        tooth,
        surface,
    };
    if (cfg.dust > 0 || cfg.oil > 0) && pool.is_empty() {
        return Err(SceneError::Contamination(
            "no tooth in view to put dust or oil on".into(),
        ));
    }
    let crest_of = |g: &ToothGeom| (g.left.1, g.right.0);
    for _ in 0..cfg.dust {
        let &&(side, k, g, _) = &pool[rng.random_range(0..pool.len())];
        let (surface, (s0, s1)) = match rng.random_range(0..3u32) {
            0 => (Surface::Crest, crest_of(&g)),
            1 => (Surface::LeftFlank, g.left),
            _ => (Surface::RightFlank, g.right),
        };
        let n = outward(pr, s0, s1);
        let at = s0 + (s1 - s0) * rng.random::<f64>();
        if rng.random::<f64>() < cfg.filing_fraction {
            let len = uni(&mut rng, cfg.filing_length_mm);
            let r = uni(&mut rng, [0.004, 0.012]);
            // Direction: from the surface outwards, within +-60 deg of the normal.
            let ang = uni(&mut rng, [-60.0, 60.0]).to_radians();
            let (s, c) = ang.sin_cos();
            let t = n.perp();
            let dir = n * c + t * s;
            let a = at - dir * (0.3 * len);
            out.push(mk(
                ContaminantKind::Filing,
                a,
                a + dir * len,
                r,
                1.0,
                0.0,
                Some((side, k)),
                Some(surface),
            ));
        } else {
            let r = uni(&mut rng, cfg.dust_size_mm);
            let c = at + n * (r * uni(&mut rng, [-0.5, 0.8]));
            out.push(mk(
                ContaminantKind::Dust,
                c,
                c,
                r,
                1.0,
                0.0,
                Some((side, k)),
                Some(surface),
            ));
        }
    }
    for _ in 0..cfg.oil {
        let &&(side, k, g, _) = &pool[rng.random_range(0..pool.len())];
        let (surface, (s0, s1)) = if rng.random::<bool>() {
            (Surface::LeftFlank, g.left)
        } else {
            (Surface::RightFlank, g.right)
        };
        let frac = uni(&mut rng, cfg.oil_length_fraction);
        let t0 = (1.0 - frac) * rng.random::<f64>();
        let a = s0 + (s1 - s0) * t0;
        let b = s0 + (s1 - s0) * (t0 + frac);
        let th = uni(&mut rng, cfg.oil_thickness_mm);
        let att = uni(&mut rng, cfg.oil_attenuation);
        out.push(mk(
            ContaminantKind::Oil,
            a,
            b,
            th,
            att,
            0.0,
            Some((side, k)),
            Some(surface),
        ));
    }
    let cam = &scene.camera;
    for _ in 0..cfg.particles {
        let r = uni(&mut rng, cfg.particle_size_mm);
        let op = uni(&mut rng, cfg.particle_opacity);
        let blur = uni(&mut rng, cfg.particle_blur_px);
        let elong = if rng.random::<f64>() < 0.3 {
            uni(&mut rng, [1.0, 4.0]) * r
        } else {
            0.0
        };
        let ang = uni(&mut rng, [0.0, std::f64::consts::PI]);
        // Rejection sampling of a place clear of the rod (by blur support + 2 radii).
        let clear = r + elong + 0.05;
        let mut placed = None;
        for _ in 0..200 {
            let p = V2::new(
                uni(&mut rng, [0.0, cam.width as f64 - 1.0]),
                uni(&mut rng, [0.0, cam.height as f64 - 1.0]),
            );
            let w = h.to_world(p);
            if !pr.contains(w) && pr.nearest(w).0 > clear {
                placed = Some(w);
                break;
            }
        }
        let Some(c) = placed else { continue };
        let d = V2::new(ang.cos(), ang.sin()) * (0.5 * elong);
        out.push(mk(
            ContaminantKind::Particle,
            c - d,
            c + d,
            r,
            op,
            blur,
            None,
            None,
        ));
    }
    Ok(out)
}
