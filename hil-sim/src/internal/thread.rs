//! The tapered API 5B round thread of a tubing coupling as a helical surface
//! `rho(z, theta)` about the `Z` axis.
//!
//! # Thread form (API 5B 8-round, as used here)
//!
//! 60 deg included angle with the bisector perpendicular to the axis; sharp-V height
//! `H = P / (2 tan 30 deg) = 0.866 P`; crest and root rounded with arcs tangent to the
//! flanks; crest truncation `S_c = 0.120 P + 0.005 in = 0.020 in`, root truncation
//! `S_r = 0.120 P + 0.002 in = 0.017 in`, so the thread (tooth) height is
//! `h = H - S_c - S_r = 0.626 P - 0.007 in = 0.07125 in = 1.80975 mm` for `P = 1/8 in`
//! (the brief's 0.0712 in). For a 60 deg flank pair an arc tangent to both flanks has
//! radius equal to the truncation. Taper 1:16 on the diameter (62.5 mm/m). These are
//! the API 5B values as we know them; the seed names the standard but prints no form
//! numbers (its Table 3 is an image). All of them are parameters.
//!
//! # Surface
//!
//! `rho(z, theta) = r_p + (taper / 2) z + delta(z - z_0 - P theta / (2 pi))`: the pitch
//! cone (radius `r_p` at `z = 0`, growing towards the coupling face at `+Z`) plus the
//! periodic radial deviation `delta` of the thread form (measured radially, i.e.
//! perpendicular to the axis), advanced along a right-hand helix. For the internal
//! thread the crest (tooth tip) is the *smallest* radius. In a fixed meridian the
//! section is the thread form itself, so pitch, tooth height (radial distance between
//! the crest and root envelopes) and taper are exactly `P`, `h` and `taper`; the two
//! sides of the longitudinal section (`theta = -90` and `+90` deg) are offset by `P/2`.

use std::f64::consts::TAU;

/// mm per inch.
pub const MM_PER_INCH: f64 = 25.4;

/// Where a profile point lies on the thread form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feature {
    /// On the crest arc (tooth tip, smallest radius).
    Crest,
    /// On a straight flank.
    Flank,
    /// On the root arc (groove bottom, largest radius).
    Root,
}

/// A validated round-thread form with its taper and helix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundThread {
    /// Pitch (mm).
    pub pitch: f64,
    /// Flank half angle (rad).
    pub half_angle: f64,
    /// Crest truncation (mm).
    pub crest_trunc: f64,
    /// Root truncation (mm).
    pub root_trunc: f64,
    /// Taper: change of diameter per length (dimensionless, 1/16).
    pub taper: f64,
    /// Pitch radius at `z = 0` (mm).
    pub pitch_radius: f64,
    /// Axial position of a crest bisector at `theta = 0` (mm).
    pub phase: f64,
    rho_c: f64,
    rho_r: f64,
    sharp_h: f64,
}

impl RoundThread {
    /// Checked constructor: `Err` names the bad parameter.
    pub fn new(
        pitch: f64,
        half_angle: f64,
        crest_trunc: f64,
        root_trunc: f64,
        taper: f64,
        pitch_radius: f64,
        phase: f64,
    ) -> Result<Self, String> {
        let all = [
            pitch,
            half_angle,
            crest_trunc,
            root_trunc,
            taper,
            pitch_radius,
            phase,
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return Err("thread parameters must be finite".into());
        }
        if pitch <= 0.0 {
            return Err("pitch must be > 0".into());
        }
        if !(0.05..=1.5).contains(&half_angle) {
            return Err("flank half angle must be within 3..85 deg".into());
        }
        let sharp_h = pitch / (2.0 * half_angle.tan());
        let (s, c) = half_angle.sin_cos();
        let k = s / (1.0 - s);
        let (rho_c, rho_r) = (crest_trunc * k, root_trunc * k);
        if crest_trunc < 0.0 || root_trunc < 0.0 || (rho_c + rho_r) * c > 0.5 * pitch {
            return Err("truncations must be >= 0 and leave a straight flank".into());
        }
        // A negative taper: the coupling seen from its narrow end (the diameter
        // shrinks towards the camera).
        if taper.is_nan() || taper.abs() >= 0.5 {
            return Err("taper must be within -0.5..0.5".into());
        }
        if pitch_radius <= sharp_h {
            return Err("coupling radius must exceed the thread height".into());
        }
        Ok(RoundThread {
            pitch,
            half_angle,
            crest_trunc,
            root_trunc,
            taper,
            pitch_radius,
            phase,
            rho_c,
            rho_r,
            sharp_h,
        })
    }

    /// Sharp-V height `H` (mm).
    pub fn sharp_height(&self) -> f64 {
        self.sharp_h
    }

    /// Tooth height `H - S_c - S_r` (mm).
    pub fn tooth_height(&self) -> f64 {
        self.sharp_h - self.crest_trunc - self.root_trunc
    }

    /// Crest arc radius (mm).
    pub fn crest_radius(&self) -> f64 {
        self.rho_c
    }

    /// Root arc radius (mm).
    pub fn root_radius(&self) -> f64 {
        self.rho_r
    }

    /// Axial coordinate in the thread form of `(z, theta)`, reduced to `[-P/2, P/2)`
    /// with the crest bisector at 0.
    pub fn form_coordinate(&self, z: f64, theta: f64) -> f64 {
        let u = z - self.phase - self.pitch * theta / TAU;
        u - self.pitch * (u / self.pitch + 0.5).floor()
    }

    /// Radial deviation from the pitch cone and the feature at form coordinate `w`.
    pub fn delta(&self, w: f64) -> (f64, Feature) {
        let (s, c) = self.half_angle.sin_cos();
        let a = w.abs();
        let b = 0.5 * self.pitch - a;
        let hh = 0.5 * self.sharp_h;
        if a <= self.rho_c * c {
            (
                -hh + self.rho_c / s - (self.rho_c * self.rho_c - a * a).max(0.0).sqrt(),
                Feature::Crest,
            )
        } else if b <= self.rho_r * c {
            (
                hh - self.rho_r / s + (self.rho_r * self.rho_r - b * b).max(0.0).sqrt(),
                Feature::Root,
            )
        } else {
            (-hh + a / self.half_angle.tan(), Feature::Flank)
        }
    }

    /// Pitch-cone radius at `z` (mm).
    pub fn cone(&self, z: f64) -> f64 {
        self.pitch_radius + 0.5 * self.taper * z
    }

    /// Surface radius at `(z, theta)` and its feature.
    pub fn radius(&self, z: f64, theta: f64) -> (f64, Feature) {
        let (d, f) = self.delta(self.form_coordinate(z, theta));
        (self.cone(z) + d, f)
    }

    /// Radius of the crest envelope at `z` (mm).
    pub fn crest_envelope(&self, z: f64) -> f64 {
        self.cone(z) - 0.5 * self.sharp_h + self.crest_trunc
    }

    /// Radius of the root envelope at `z` (mm).
    pub fn root_envelope(&self, z: f64) -> f64 {
        self.cone(z) + 0.5 * self.sharp_h - self.root_trunc
    }

    /// Whether a world point lies inside the coupling's material (beyond the surface).
    pub fn in_material(&self, p: &super::geometry::V3) -> bool {
        let theta = p.y.atan2(p.x);
        p.x.hypot(p.y) > self.radius(p.z, theta).0 + 1e-9
    }
}
