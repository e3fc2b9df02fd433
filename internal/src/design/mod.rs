//! Optical design tool for the internal-thread system (issue 7 item 5; seed 001 sec. 3
//! "3D OPMs", sec. 5.1): the 3D imaging and laser-projection optical path model, the
//! accessibility constraints, the sensitivity of every imaging parameter to every
//! structural parameter (seed Table 1 / Fig. 5) and the Levenberg-Marquardt search for
//! structural parameters that meet a requirement (seed sec. 5.1, Table 2).
//!
//! ```text
//!  Structure (h, l, phi, d1, gamma, f, Sx, Sy; requirement r, dz)
//!     │ model::evaluate: rays as lines, the mirror I1 as a plane (seed Eq. 2 in vector
//!     │ form), reflections with [I - 2nn^T, 2dn]
//!     ▼
//!  sensor corners l1..l4 ─► F1..F4 on I1 ─► mirrored camera O_cr ─► J1..J4 on Y = -r
//!  laser O_e ─► F5, F6 on I1 ─► mirrored laser O_er ─► J5, J6 on Y = -r
//!  J5r, J6r (mirrored back) ─► F_c1, F_c2 on I1, F_I2 on Z = dz
//!     ▼
//!  Evaluation: FoV trapezoid H_a, L1, L2; prism H1, H2, L3, L4; d_l, U_r, D_w,
//!              |F_c2|, |F_I2| (F_m); visible strip and teeth in view
//!     ├─► sensitivity::table   central differences, one structural parameter at a time
//!     └─► optimise::optimise   LM (calib::refine) on squared-hinge residuals
//! ```
//!
//! Units: mm for every length (h, l, d1, Sx, Sy, f, r, dz and all outputs), degrees
//! for phi and gamma at the interface (radians inside `model`), teeth are a count of
//! pitches (real-valued; the whole count is its floor). Sensitivities are mm per mm or
//! mm per degree (teeth per mm / per degree for the tooth count).
//!
//! Frame (seed sec. 3.1, Fig. 2): origin O at the laser axis on the prism's top edge,
//! Z along the laser axis towards the camera, Y horizontal to the right, X = Y x Z
//! (right-handed; the camera sits at X = -h). Only the right half of the sensor and the
//! left mirror I1 are modelled: the system is symmetric about Y = 0.
//!
//! # Seed corrections (seed 001, sec. 3)
//!
//! The seed's closed forms were re-derived from its own construction (line-plane
//! intersections and mirror reflections); `model` computes every point by that
//! construction and the tests compare the seed's printed closed forms against it.
//! These printed expressions are wrong or ambiguous:
//!
//! 1. **Mirror I1**: the seed states `n1 = (0, sqrt2/2, sqrt2/2)` and
//!    `M_f1 = [[1,0,0,0],[0,0,-1,0],[0,-1,0,0],[0,0,0,1]]` (the plane `y + z = 0`), but
//!    every point it derives from them (F1..F4 with `y = z`, F6, `O_cr = (-h, l, 0)`,
//!    `O_er = (0, d1, 0)`, `J6r`) lies on, or is reflected in, the plane `y = z`, i.e.
//!    `n1 = (0, sqrt2/2, -sqrt2/2)` and `M_f1` swapping y and z without the signs. Only
//!    `y = z` sends the camera's rays to the wall at `Y = -r` and keeps the mirror below
//!    the top edge (z <= 0): we use it.
//! 2. **O_cr F1**: the seed prints the y component as `(l + Sx l)/(Sx - a)`; it is
//!    `l a/(Sx - a)` (the seed's own J1 follows only from the latter).
//! 3. **H_a**: printed `|(l + r)(d/c + b/a)|`; from the seed's J3x and J4x it is
//!    `|(l + r)(d/c - b/a)|`. With c < 0 (any practical f) the printed form gives the
//!    difference of the two offsets instead of their sum: 149 mm instead of 68 mm at
//!    the seed's sec. 3.3 defaults.
//! 4. **F_c2x and H2**: printed `(h r - tan(gamma/2)(d1 + r))/(l + r - tan(gamma/2)(d1 + r))`,
//!    which mixes mm² with mm and does not reduce to F_c1x when gamma -> 0. The
//!    intersection of O_c J6r with I1 gives `-h (r - T)/(l + r - T)` with
//!    `T = tan(gamma/2)(d1 + r)`; H2 is its absolute value.
//! 5. **L4 and F_I2y** use `d` where `d1` is meant (`d` is already
//!    `Sy cos(phi) + 2 f sin(phi)` and, in sec. 4, the mirror distance).
//! 6. **The containment inequalities**: the seed writes `J3x <= J5x <= J4x` next to
//!    `U_r = J4x - J6x < 0` and `D_w = J6x - J3x < 0`, which say `J4x < J6x < J3x`; the
//!    latter is what the geometry gives (J4x < 0 < J3x at every Fig. 4 configuration)
//!    and what we check. J5 lies on the edge J3J4 (z = 0), not on J2J3 as printed.
//! 7. **d_l uses J1 only** (the shorter parallel side J1J4, "the length difference is
//!    small enough"). That is conservative: the strip at x = 0 is actually cut by the
//!    slanted side J1J2. We report d_l as the seed defines it and, separately, the
//!    visible strip length at x = 0 from the exact side, from which the teeth in view
//!    are counted.
//! 8. **Angle name**: sec. 3.1 names the camera angle theta, every formula uses phi.
//! 9. **Sec. 3.3 ranges**: the default h = 50 mm lies outside the stated sweep range
//!    h = [35, 45] mm; Table 1's values are not in the text we have (only its title),
//!    so only its "red" (zero-sensitivity) pattern can be checked, which the tests do.
//! 10. **Sec. 5.1** quotes an object distance of 150 mm and a 90 mm x 60 mm FoV with
//!     a 12 mm lens and a 1.6 MP sensor: at 150 mm a 12 mm lens needs a 7.2 mm x 4.8 mm
//!     sensor for that FoV, larger than the 4.8 mm x 3.6 mm of sec. 3.3 and than 1.6 MP
//!     sensors with 3.45 um pixels (about 5.0 mm x 3.7 mm). Table 2's values are not in
//!     the text either, so the optimiser is tested on its own terms. Our
//!     `object_distance`, (l + r)/cos(phi) along the mirrored axis, is 188-213 mm at
//!     the seed's sec. 3.3 values and its couplings: the 150 mm is not reproduced.
//! 11. **Sec. 3.3 rankings**: "the impacts on the size of the mirrored FoV are ranked
//!     f, Sy, r, phi, Sx, l, d1, gamma" puts r third and l sixth, but H_a, L1 and L2
//!     depend on l and r only through l + r (identical sensitivities in our table), and
//!     not at all on d1 and gamma. "The influence on the prism size is ranked h, l,
//!     phi, d1, gamma, f, Sx, Sy, r" lists phi, f, Sx, Sy, which H1, H2, L3, L4 do not
//!     depend on (F_c1, F_c2 and F6 involve neither the lens nor the sensor), and ranks
//!     r, which they do depend on, last. The list for the end-face occlusion (h, l, r,
//!     gamma, d1, dz) matches F_m's dependence set. The rankings depend on the units
//!     (per mm against per degree), which the seed does not state.
//! 12. **Sensor half**: each mirror sees half of the sensor along Y, so L1, L2 scale
//!     with Sx/2 over f (the seed's `Sx/a` with a ~ 2f): Sx is the full sensor width,
//!     not the half used per mirror.

pub mod model;
pub mod optimise;
pub mod sensitivity;

pub use model::{Evaluation, evaluate};
pub use optimise::{OptimiseOptions, OptimiseReport, optimise};
pub use sensitivity::{SensitivityTable, Steps, table as sensitivity_table};

use serde::Serialize;

/// A structural parameter (or a measurement requirement treated like one), in the
/// order of the seed's Fig. 5 panels (a)-(j).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    /// Camera optical centre below the plane X = 0, mm.
    H,
    /// Camera optical centre from the plane Z = 0, mm.
    L,
    /// Angle between the camera axis and the laser axis, degrees.
    Phi,
    /// Laser centre to the prism's top edge, mm.
    D1,
    /// Laser fan (emission) angle, degrees.
    Gamma,
    /// Focal length, mm.
    F,
    /// Sensor dimension along Y (horizontal), mm; each mirror uses half of it.
    Sx,
    /// Sensor dimension in the XZ plane (vertical), mm.
    Sy,
    /// Coupling (thread) radius: the object plane is Y = -r, mm.
    R,
    /// Feed depth of the prism's top edge below the coupling's end face, mm.
    Dz,
}

impl Param {
    /// All parameters, in the seed's Fig. 5 order.
    pub const ALL: [Param; 10] = [
        Param::H,
        Param::L,
        Param::Phi,
        Param::D1,
        Param::Gamma,
        Param::F,
        Param::Sx,
        Param::Sy,
        Param::R,
        Param::Dz,
    ];

    /// The command-line / JSON name.
    pub fn key(self) -> &'static str {
        match self {
            Param::H => "h",
            Param::L => "l",
            Param::Phi => "phi",
            Param::D1 => "d1",
            Param::Gamma => "gamma",
            Param::F => "f",
            Param::Sx => "sx",
            Param::Sy => "sy",
            Param::R => "r",
            Param::Dz => "dz",
        }
    }

    /// The unit of the parameter.
    pub fn unit(self) -> &'static str {
        if self.is_angle() { "deg" } else { "mm" }
    }

    /// Whether the parameter is an angle (degrees).
    pub fn is_angle(self) -> bool {
        matches!(self, Param::Phi | Param::Gamma)
    }

    /// Parses a name as printed by [`Param::key`].
    pub fn parse(s: &str) -> Result<Param, DesignError> {
        Param::ALL
            .into_iter()
            .find(|p| p.key().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| DesignError::UnknownParameter(s.trim().to_string()))
    }
}

/// The structural parameters and the measurement requirements r, dz (seed sec. 3.1,
/// 3.3). Lengths in mm, angles in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Structure {
    /// Camera optical centre below the plane X = 0, mm.
    pub h: f64,
    /// Camera optical centre from the plane Z = 0, mm.
    pub l: f64,
    /// Camera axis to laser axis, degrees.
    pub phi: f64,
    /// Laser centre to the prism's top edge, mm.
    pub d1: f64,
    /// Laser fan angle, degrees.
    pub gamma: f64,
    /// Focal length, mm.
    pub f: f64,
    /// Sensor size along Y, mm.
    pub sx: f64,
    /// Sensor size in the XZ plane, mm.
    pub sy: f64,
    /// Coupling radius, mm.
    pub r: f64,
    /// Feed depth, mm.
    pub dz: f64,
}

impl Structure {
    /// The seed's sec. 3.3 constant values (the centre of its Fig. 5 sweeps).
    pub const SEED_DEFAULT: Structure = Structure {
        h: 50.0,
        l: 140.0,
        phi: 20.0,
        d1: 90.0,
        gamma: 30.0,
        f: 12.0,
        sx: 4.8,
        sy: 3.6,
        r: 60.0,
        dz: 20.0,
    };
    /// Seed Fig. 4 (a).
    pub const FIG4A: Structure = Structure {
        h: 50.0,
        l: 140.0,
        phi: 15.0,
        d1: 80.0,
        gamma: 30.0,
        f: 12.0,
        sx: 4.8,
        sy: 3.6,
        r: 75.0,
        dz: 20.0,
    };
    /// Seed Fig. 4 (b).
    pub const FIG4B: Structure = Structure {
        h: 60.0,
        l: 130.0,
        phi: 20.0,
        d1: 80.0,
        gamma: 30.0,
        f: 12.0,
        sx: 4.8,
        sy: 3.6,
        r: 60.0,
        dz: 20.0,
    };
    /// Seed Fig. 4 (c).
    pub const FIG4C: Structure = Structure {
        h: 50.0,
        l: 140.0,
        phi: 20.0,
        d1: 100.0,
        gamma: 20.0,
        f: 12.0,
        sx: 4.8,
        sy: 3.6,
        r: 60.0,
        dz: 20.0,
    };

    /// The named presets: `seed-3.3`, `fig4a`, `fig4b`, `fig4c`.
    pub const PRESETS: [(&'static str, Structure); 4] = [
        ("seed-3.3", Structure::SEED_DEFAULT),
        ("fig4a", Structure::FIG4A),
        ("fig4b", Structure::FIG4B),
        ("fig4c", Structure::FIG4C),
    ];

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Structure, DesignError> {
        Structure::PRESETS
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, s)| *s)
            .ok_or_else(|| DesignError::UnknownPreset(name.to_string()))
    }

    /// One parameter's value.
    pub fn get(&self, p: Param) -> f64 {
        match p {
            Param::H => self.h,
            Param::L => self.l,
            Param::Phi => self.phi,
            Param::D1 => self.d1,
            Param::Gamma => self.gamma,
            Param::F => self.f,
            Param::Sx => self.sx,
            Param::Sy => self.sy,
            Param::R => self.r,
            Param::Dz => self.dz,
        }
    }

    /// Sets one parameter.
    pub fn set(&mut self, p: Param, v: f64) {
        match p {
            Param::H => self.h = v,
            Param::L => self.l = v,
            Param::Phi => self.phi = v,
            Param::D1 => self.d1 = v,
            Param::Gamma => self.gamma = v,
            Param::F => self.f = v,
            Param::Sx => self.sx = v,
            Param::Sy => self.sy = v,
            Param::R => self.r = v,
            Param::Dz => self.dz = v,
        }
    }

    /// Checks the ranges the model needs (before any ray is traced): every length
    /// finite, f, Sx, Sy, r, d1, l > 0, h >= 0, dz >= 0 and below l (the camera stays
    /// outside the coupling), 0 < gamma < 90 deg (the fan's edge ray must meet the 45
    /// deg mirror), -90 < phi < 90 deg.
    pub fn validate(&self) -> Result<(), DesignError> {
        for p in Param::ALL {
            let v = self.get(p);
            if !v.is_finite() {
                return Err(DesignError::invalid(p, v, "not a finite number"));
            }
        }
        for p in [
            Param::F,
            Param::Sx,
            Param::Sy,
            Param::R,
            Param::D1,
            Param::L,
        ] {
            if self.get(p) <= 0.0 {
                return Err(DesignError::invalid(p, self.get(p), "must be > 0"));
            }
        }
        if self.h < 0.0 {
            return Err(DesignError::invalid(Param::H, self.h, "must be >= 0"));
        }
        if self.dz < 0.0 || self.dz >= self.l {
            return Err(DesignError::invalid(
                Param::Dz,
                self.dz,
                "must be >= 0 and below l (the camera outside the coupling)",
            ));
        }
        if self.gamma <= 0.0 || self.gamma >= 90.0 {
            return Err(DesignError::invalid(
                Param::Gamma,
                self.gamma,
                "must be in (0, 90) deg (the fan's edge ray must meet the 45 deg mirror)",
            ));
        }
        if self.phi <= -90.0 || self.phi >= 90.0 {
            return Err(DesignError::invalid(
                Param::Phi,
                self.phi,
                "must be in (-90, 90) deg",
            ));
        }
        Ok(())
    }
}

/// The measurement requirement of seed sec. 5.1 beyond r and dz: the thread pitch and
/// the minimum number of teeth the laser strip must show.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Requirement {
    /// Thread pitch, mm (API 5B round thread, 8 threads per inch: 3.175 mm).
    pub pitch: f64,
    /// Minimum teeth in view (the seed: 11, so that pitch over 10 threads is measured
    /// in one shot).
    pub min_teeth: f64,
}

impl Default for Requirement {
    fn default() -> Self {
        Requirement {
            pitch: 25.4 / 8.0,
            min_teeth: 11.0,
        }
    }
}

/// Bad design input, or a geometry the optical path model cannot evaluate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A parameter out of its range.
    #[error("{name} = {value} {unit}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Its unit.
        unit: &'static str,
        /// Why.
        reason: &'static str,
    },
    /// A ray of the model does not reach the surface it must reach.
    #[error("ray {ray} does not reach {surface} (parallel to it or pointing away)")]
    RayMisses {
        /// Which ray (e.g. "l1 O_c").
        ray: &'static str,
        /// Which surface.
        surface: &'static str,
    },
    /// No such parameter name.
    #[error("unknown parameter {0:?} (known: h, l, phi, d1, gamma, f, sx, sy, r, dz)")]
    UnknownParameter(String),
    /// No such preset.
    #[error("unknown preset {0:?} (known: seed-3.3, fig4a, fig4b, fig4c)")]
    UnknownPreset(String),
    /// A requirement out of range.
    #[error("requirement {name} = {value}: {reason}")]
    InvalidRequirement {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// The optimiser could not start (the start is outside the model's domain).
    #[error("optimisation cannot start: {0}")]
    CannotStart(String),
}

impl DesignError {
    fn invalid(p: Param, value: f64, reason: &'static str) -> DesignError {
        DesignError::InvalidParameter {
            name: p.key(),
            value,
            unit: p.unit(),
            reason,
        }
    }
}
