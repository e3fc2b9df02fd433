//! The seed's 3D optical path model (seed 001 sec. 3.1-3.2), evaluated by
//! construction: every point is a line-plane intersection (seed Eq. 2, here in vector
//! form `S = P + ((X0 - P)·n / (v·n)) v`, identical to the seed's component form) or a
//! mirror reflection (`M = [I - 2nn^T, 2dn]`, seed sec. 3.1 and Eq. 9). The seed's
//! closed forms (with the corrections listed in the module doc of `design`) are
//! reproduced in the tests to 1e-9 mm.
//!
//! Invariants: a returned [`Evaluation`] has every camera and laser ray going forwards
//! (positive line parameter) to the surface it must reach; the trapezoid corners are
//! line intersections (seed Eq. 2), flagged when their mirror point lies beyond the
//! wall.

use super::{DesignError, Requirement, Structure};
use nalgebra::Vector3;
use serde::Serialize;

type V3 = Vector3<f64>;

/// The mirror I1: the plane y = z through the top edge (the X axis), unit normal
/// (0, sqrt2/2, -sqrt2/2); d = 0 (seed correction 1).
fn mirror_normal() -> V3 {
    V3::new(0.0, 1.0, -1.0) / 2f64.sqrt()
}

/// Reflection in I1 (`I - 2nn^T`, d = 0): swaps y and z.
fn reflect(p: &V3) -> V3 {
    let n = mirror_normal();
    p - 2.0 * p.dot(&n) * n
}

/// Seed Eq. (2): the intersection of the line through `p` with direction `v` and the
/// plane through `x0` with normal `n`, with the line parameter k (`p + k v`). `None`
/// when the line is parallel to the plane (F = 0 in the seed's notation).
fn line_plane(p: &V3, v: &V3, x0: &V3, n: &V3) -> Option<(V3, f64)> {
    let den = v.dot(n);
    if den.abs() < 1e-12 * v.norm() * n.norm() {
        return None;
    }
    let k = (x0 - p).dot(n) / den;
    Some((p + k * v, k))
}

/// Forward intersection: the ray from `p` along `v` must reach the plane at k > 0.
fn ray_plane(
    p: &V3,
    v: &V3,
    x0: &V3,
    n: &V3,
    ray: &'static str,
    surface: &'static str,
) -> Result<(V3, f64), DesignError> {
    match line_plane(p, v, x0, n) {
        Some((s, k)) if k > 0.0 => Ok((s, k)),
        _ => Err(DesignError::RayMisses { ray, surface }),
    }
}

/// A point, mm, for JSON and the tables.
pub type Point = [f64; 3];

fn pt(v: &V3) -> Point {
    [v.x, v.y, v.z]
}

/// Every point of the construction (seed notation), mm.
#[derive(Clone, Debug, Serialize)]
pub struct Points {
    /// Camera optical centre O_c = (-h, 0, l).
    pub o_c: Point,
    /// Right-half sensor corners l1..l4.
    pub l: [Point; 4],
    /// Sensor-corner rays on I1: F1..F4.
    pub f: [Point; 4],
    /// Mirrored camera centre O_cr.
    pub o_cr: Point,
    /// FoV trapezoid on Y = -r: J1..J4.
    pub j: [Point; 4],
    /// Laser centre O_e = (0, 0, d1).
    pub o_e: Point,
    /// Mirrored laser centre O_er.
    pub o_er: Point,
    /// Laser fan on I1: F5 (the top edge), F6 (the fan's edge ray).
    pub f5: Point,
    /// See `f5`.
    pub f6: Point,
    /// Laser strip ends on Y = -r: J5, J6.
    pub j5: Point,
    /// See `j5`.
    pub j6: Point,
    /// J5 and J6 mirrored back through I1 (where the camera sees them).
    pub j5r: Point,
    /// See `j5r`.
    pub j6r: Point,
    /// O_c J5r and O_c J6r on I1: F_c1, F_c2 (the effective region's far corners).
    pub fc1: Point,
    /// See `fc1`.
    pub fc2: Point,
    /// O_c J6r on the end-face plane Z = dz.
    pub fi2: Point,
}

/// The imaging parameters: FoV trapezoid and prism size, mm.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Imaging {
    /// Trapezoid height |J3x - J4x|.
    pub h_a: f64,
    /// Long parallel side |J3z - J2z|.
    pub l1: f64,
    /// Short parallel side |J1z - J4z|.
    pub l2: f64,
    /// Prism effective region at the top edge: |F_c1x|.
    pub h1: f64,
    /// Prism effective region at F_c2: |F_c2x|.
    pub h2: f64,
    /// Along the mirror face from the top edge to F_c2.
    pub l3: f64,
    /// Along the mirror face from the top edge to F6.
    pub l4: f64,
    /// Object distance along the (mirrored) optical axis, O_cr to Y = -r:
    /// (l + r)/cos(phi) (not printed by the seed; its sec. 5.1 quotes 150 mm).
    pub object_distance: f64,
}

/// One accessibility constraint with its value and whether it holds.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Check {
    /// Value, mm.
    pub value: f64,
    /// The bound, mm.
    pub bound: f64,
    /// Whether the constraint holds.
    pub ok: bool,
}

/// The accessibility constraints of seed sec. 3.2.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Constraints {
    /// d_l = J6z - J1z > 0: the strip is no longer than the short side J1J4.
    pub d_l: Check,
    /// U_r = J4x - J6x < 0: the strip is above the trapezoid's J1J4 side.
    pub u_r: Check,
    /// D_w = J6x - J3x < 0: the strip is below the trapezoid's J2J3 side.
    pub d_w: Check,
    /// |F_c2| = sqrt(F_c2x² + F_c2y²) <= r: the prism's effective region enters the
    /// coupling.
    pub f_c2: Check,
    /// F_m = |F_I2| <= r: the camera's ray to J6 passes the end face at Z = dz.
    pub f_i2: Check,
}

impl Constraints {
    /// (name, check) pairs in the seed's order.
    pub fn list(&self) -> [(&'static str, Check); 5] {
        [
            ("d_l", self.d_l),
            ("u_r", self.u_r),
            ("d_w", self.d_w),
            ("f_c2", self.f_c2),
            ("f_i2", self.f_i2),
        ]
    }

    /// Whether every constraint holds.
    pub fn all_ok(&self) -> bool {
        self.list().iter().all(|(_, c)| c.ok)
    }
}

/// The laser strip and the teeth it shows.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Strip {
    /// |J5J6| = (r + d1) tan(gamma/2), mm.
    pub length: f64,
    /// The part of J5J6 inside the trapezoid (cut by the slanted side J1J2 at x = 0),
    /// mm.
    pub visible: f64,
    /// visible / pitch (real-valued).
    pub teeth: f64,
    /// floor(teeth): whole teeth in view.
    pub whole_teeth: u32,
    /// Whether whole_teeth >= the requirement's minimum.
    pub teeth_ok: bool,
}

/// The model evaluated at one structure.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// The structure.
    pub structure: Structure,
    /// The requirement the teeth are counted against.
    pub requirement: Requirement,
    /// Every point.
    pub points: Points,
    /// FoV and prism size.
    pub imaging: Imaging,
    /// Accessibility constraints.
    pub constraints: Constraints,
    /// Strip and teeth.
    pub strip: Strip,
    /// Per sensor-corner ray 1..4: it meets the mirror beyond the wall (|F_iy| > r), so
    /// the trapezoid corner J_i is where the seed's formula puts it but is not seen
    /// through the mirror (the ray meets the wall directly). A warning, not a
    /// constraint: the seed has none for it.
    pub corner_beyond_wall: [bool; 4],
}

impl Evaluation {
    /// Whether every constraint and the tooth count hold.
    pub fn feasible(&self) -> bool {
        self.constraints.all_ok() && self.strip.teeth_ok
    }

    /// One output by identifier (for the sensitivity table).
    pub fn output(&self, o: Output) -> f64 {
        match o {
            Output::HA => self.imaging.h_a,
            Output::L1 => self.imaging.l1,
            Output::L2 => self.imaging.l2,
            Output::H1 => self.imaging.h1,
            Output::H2 => self.imaging.h2,
            Output::L3 => self.imaging.l3,
            Output::L4 => self.imaging.l4,
            Output::Dl => self.constraints.d_l.value,
            Output::Ur => self.constraints.u_r.value,
            Output::Dw => self.constraints.d_w.value,
            Output::Fc2 => self.constraints.f_c2.value,
            Output::Fm => self.constraints.f_i2.value,
            Output::Teeth => self.strip.teeth,
        }
    }
}

/// An imaging parameter, constraint value or the tooth count: the rows of the
/// sensitivity table (seed Table 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Output {
    /// H_a, mm.
    #[serde(rename = "h_a")]
    HA,
    /// L1, mm.
    #[serde(rename = "l1")]
    L1,
    /// L2, mm.
    #[serde(rename = "l2")]
    L2,
    /// H1, mm.
    #[serde(rename = "h1")]
    H1,
    /// H2, mm.
    #[serde(rename = "h2")]
    H2,
    /// L3, mm.
    #[serde(rename = "l3")]
    L3,
    /// L4, mm.
    #[serde(rename = "l4")]
    L4,
    /// d_l, mm.
    #[serde(rename = "d_l")]
    Dl,
    /// U_r, mm.
    #[serde(rename = "u_r")]
    Ur,
    /// D_w, mm.
    #[serde(rename = "d_w")]
    Dw,
    /// |F_c2|, mm.
    #[serde(rename = "f_c2")]
    Fc2,
    /// F_m = |F_I2|, mm.
    #[serde(rename = "f_m")]
    Fm,
    /// Teeth in view (real-valued).
    #[serde(rename = "teeth")]
    Teeth,
}

impl Output {
    /// All outputs, table order.
    pub const ALL: [Output; 13] = [
        Output::HA,
        Output::L1,
        Output::L2,
        Output::H1,
        Output::H2,
        Output::L3,
        Output::L4,
        Output::Dl,
        Output::Ur,
        Output::Dw,
        Output::Fc2,
        Output::Fm,
        Output::Teeth,
    ];

    /// The printed name.
    pub fn key(self) -> &'static str {
        match self {
            Output::HA => "h_a",
            Output::L1 => "l1",
            Output::L2 => "l2",
            Output::H1 => "h1",
            Output::H2 => "h2",
            Output::L3 => "l3",
            Output::L4 => "l4",
            Output::Dl => "d_l",
            Output::Ur => "u_r",
            Output::Dw => "d_w",
            Output::Fc2 => "f_c2",
            Output::Fm => "f_m",
            Output::Teeth => "teeth",
        }
    }

    /// The unit of the output.
    pub fn unit(self) -> &'static str {
        if self == Output::Teeth { "teeth" } else { "mm" }
    }
}

/// The seed's sensor-corner shorthands (sec. 3.1): a, b, c, d, mm.
pub fn abcd(s: &Structure) -> (f64, f64, f64, f64) {
    let (sn, cs) = s.phi.to_radians().sin_cos();
    (
        s.sy * sn + 2.0 * s.f * cs,
        s.sy * cs - 2.0 * s.f * sn,
        s.sy * sn - 2.0 * s.f * cs,
        s.sy * cs + 2.0 * s.f * sn,
    )
}

fn check_requirement(req: &Requirement) -> Result<(), DesignError> {
    if !(req.pitch.is_finite() && req.pitch > 0.0) {
        return Err(DesignError::InvalidRequirement {
            name: "pitch",
            value: req.pitch,
            reason: "must be > 0 mm",
        });
    }
    if !(req.min_teeth.is_finite() && req.min_teeth >= 0.0) {
        return Err(DesignError::InvalidRequirement {
            name: "min_teeth",
            value: req.min_teeth,
            reason: "must be >= 0",
        });
    }
    Ok(())
}

/// Evaluates the model at `s` (validated first), counting teeth against `req`.
pub fn evaluate(s: &Structure, req: &Requirement) -> Result<Evaluation, DesignError> {
    s.validate()?;
    check_requirement(req)?;
    let (a, b, c, d) = abcd(s);
    let origin = V3::zeros();
    let nm = mirror_normal();
    let wall_p = V3::new(0.0, -s.r, 0.0);
    let wall_n = V3::new(0.0, 1.0, 0.0);

    // Imaging optical path (sec. 3.1): sensor corners behind O_c, rays l_i -> O_c.
    let o_c = V3::new(-s.h, 0.0, s.l);
    let l = [
        V3::new(b / 2.0 - s.h, s.sx / 2.0, s.l + a / 2.0),
        V3::new(-d / 2.0 - s.h, s.sx / 2.0, s.l - c / 2.0),
        V3::new(-d / 2.0 - s.h, 0.0, s.l - c / 2.0),
        V3::new(b / 2.0 - s.h, 0.0, s.l + a / 2.0),
    ];
    const RAYS: [&str; 4] = ["l1 O_c", "l2 O_c", "l3 O_c", "l4 O_c"];
    const MIRRORED: [&str; 4] = ["O_cr F1", "O_cr F2", "O_cr F3", "O_cr F4"];
    let o_cr = reflect(&o_c);
    let mut f = [V3::zeros(); 4];
    let mut j = [V3::zeros(); 4];
    let mut beyond = [false; 4];
    for i in 0..4 {
        let (fi, _) = ray_plane(&o_c, &(o_c - l[i]), &origin, &nm, RAYS[i], "mirror I1")?;
        // The reflected ray continues from F_i away from O_cr; it must reach the wall
        // beyond the mirror (line parameter > 1 from O_cr).
        // The reflected ray continues from F_i away from O_cr to the wall. A line
        // parameter below 1 (from O_cr) means F_i lies beyond the wall (|F_iy| > r):
        // that corner of the trapezoid is not reached through the mirror; it is kept
        // (the seed's formula) and flagged.
        let (ji, k) =
            line_plane(&o_cr, &(fi - o_cr), &wall_p, &wall_n).ok_or(DesignError::RayMisses {
                ray: MIRRORED[i],
                surface: "Y = -r",
            })?;
        beyond[i] = k < 1.0;
        f[i] = fi;
        j[i] = ji;
    }

    // Laser projection (sec. 3.2): fan of half-angle gamma/2 towards -y from O_e.
    let o_e = V3::new(0.0, 0.0, s.d1);
    let half = (s.gamma / 2.0).to_radians();
    let edge_dir = V3::new(0.0, -half.sin(), -half.cos());
    let f5 = origin;
    let (f6, _) = ray_plane(&o_e, &edge_dir, &origin, &nm, "O_e F6", "mirror I1")?;
    let o_er = reflect(&o_e);
    let (j5, _) = ray_plane(&o_er, &(f5 - o_er), &wall_p, &wall_n, "O_er F5", "Y = -r")?;
    let (j6, _) = ray_plane(&o_er, &(f6 - o_er), &wall_p, &wall_n, "O_er F6", "Y = -r")?;
    let j5r = reflect(&j5);
    let j6r = reflect(&j6);
    let (fc1, _) = ray_plane(&o_c, &(j5r - o_c), &origin, &nm, "O_c J5r", "mirror I1")?;
    let (fc2, _) = ray_plane(&o_c, &(j6r - o_c), &origin, &nm, "O_c J6r", "mirror I1")?;
    let (fi2, _) = ray_plane(
        &o_c,
        &(j6r - o_c),
        &V3::new(0.0, 0.0, s.dz),
        &V3::new(0.0, 0.0, 1.0),
        "O_c J6r",
        "end face Z = dz",
    )?;

    // Distance along the mirror face from the top edge: the component along the face's
    // down-slope direction (0, -1, -1)/sqrt2.
    let along_face = |p: &V3| (-(p.y + p.z) / 2f64.sqrt()).abs();
    let imaging = Imaging {
        h_a: (j[2].x - j[3].x).abs(),
        l1: (j[2].z - j[1].z).abs(),
        l2: (j[0].z - j[3].z).abs(),
        h1: fc1.x.abs(),
        h2: fc2.x.abs(),
        l3: along_face(&fc2),
        l4: along_face(&f6),
        object_distance: (s.l + s.r) / s.phi.to_radians().cos(),
    };
    let radial = |p: &V3| p.x.hypot(p.y);
    let d_l = j6.z - j[0].z;
    let u_r = j[3].x - j6.x;
    let d_w = j6.x - j[2].x;
    let constraints = Constraints {
        d_l: Check {
            value: d_l,
            bound: 0.0,
            ok: d_l > 0.0,
        },
        u_r: Check {
            value: u_r,
            bound: 0.0,
            ok: u_r < 0.0,
        },
        d_w: Check {
            value: d_w,
            bound: 0.0,
            ok: d_w < 0.0,
        },
        f_c2: Check {
            value: radial(&fc2),
            bound: s.r,
            ok: radial(&fc2) <= s.r,
        },
        f_i2: Check {
            value: radial(&fi2),
            bound: s.r,
            ok: radial(&fi2) <= s.r,
        },
    };

    // The strip runs along x = 0 from J5 (z = 0) to J6; the trapezoid at x = 0 spans
    // z from 0 (edge J3J4) to the slanted side J1J2.
    let length = (j6 - j5).norm();
    let visible = if j[3].x <= 0.0 && 0.0 <= j[2].x && j[2].x > j[3].x {
        let t = (0.0 - j[0].x) / (j[1].x - j[0].x);
        let z_side = j[0].z + t * (j[1].z - j[0].z);
        length.min(z_side.abs())
    } else {
        0.0
    };
    let teeth = visible / req.pitch;
    // Guard against 10.999999999 from rounding: a tooth within 1e-9 counts.
    let whole = (teeth + 1e-9).floor().max(0.0);
    let strip = Strip {
        length,
        visible,
        teeth,
        whole_teeth: whole as u32,
        teeth_ok: whole >= req.min_teeth,
    };

    Ok(Evaluation {
        structure: *s,
        requirement: *req,
        points: Points {
            o_c: pt(&o_c),
            l: l.map(|v| pt(&v)),
            f: f.map(|v| pt(&v)),
            o_cr: pt(&o_cr),
            j: j.map(|v| pt(&v)),
            o_e: pt(&o_e),
            o_er: pt(&o_er),
            f5: pt(&f5),
            f6: pt(&f6),
            j5: pt(&j5),
            j6: pt(&j6),
            j5r: pt(&j5r),
            j6r: pt(&j6r),
            fc1: pt(&fc1),
            fc2: pt(&fc2),
            fi2: pt(&fi2),
        },
        imaging,
        constraints,
        strip,
        corner_beyond_wall: beyond,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(s: &Structure) -> Evaluation {
        evaluate(s, &Requirement::default()).unwrap()
    }

    const CONFIGS: [Structure; 4] = [
        Structure::SEED_DEFAULT,
        Structure::FIG4A,
        Structure::FIG4B,
        Structure::FIG4C,
    ];

    fn close(a: f64, b: f64, what: &str) {
        assert!(
            (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
            "{what}: model {a} vs seed {b}"
        );
    }

    fn close3(a: Point, b: [f64; 3], what: &str) {
        for k in 0..3 {
            close(a[k], b[k], what);
        }
    }

    /// The seed's printed closed forms (sec. 3.1-3.2), verbatim except where marked
    /// "corrected", against the construction.
    #[test]
    fn seed_closed_forms_at_fig4_configurations() {
        for s in CONFIGS {
            let e = eval(&s);
            let (a, b, c, d) = abcd(&s);
            let (h, l, r, sx, d1, dz) = (s.h, s.l, s.r, s.sx, s.d1, s.dz);
            let t = (s.gamma / 2.0).to_radians().tan();
            let tt = t * (d1 + r);
            let p = &e.points;
            close3(
                p.f[0],
                [
                    (h * sx - h * a - l * b) / (a - sx),
                    -sx * l / (a - sx),
                    -sx * l / (a - sx),
                ],
                "F1",
            );
            close3(
                p.f[1],
                [
                    -(h * sx + h * c + l * d) / (c + sx),
                    sx * l / (c + sx),
                    sx * l / (c + sx),
                ],
                "F2",
            );
            close3(p.f[2], [-(h * c + l * d) / c, 0.0, 0.0], "F3");
            close3(p.f[3], [-(h * a + l * b) / a, 0.0, 0.0], "F4");
            close3(p.o_cr, [-h, l, 0.0], "O_cr");
            // O_cr F1, y corrected (seed correction 2).
            let ocf1 = [
                p.f[0][0] - p.o_cr[0],
                p.f[0][1] - p.o_cr[1],
                p.f[0][2] - p.o_cr[2],
            ];
            close3(
                ocf1,
                [l * b / (sx - a), l * a / (sx - a), sx * l / (sx - a)],
                "O_cr F1",
            );
            close3(
                p.j[0],
                [(-b * l - b * r - h * a) / a, -r, -sx * (l + r) / a],
                "J1",
            );
            close3(
                p.j[1],
                [(-l * d - r * d - h * c) / c, -r, sx * (l + r) / c],
                "J2",
            );
            close3(p.j[2], [(-l * d - r * d - h * c) / c, -r, 0.0], "J3");
            close3(p.j[3], [(-b * l - b * r - h * a) / a, -r, 0.0], "J4");
            // H_a corrected (seed correction 3); L1, L2 as printed.
            close(e.imaging.h_a, ((l + r) * (d / c - b / a)).abs(), "H_a");
            close(e.imaging.l1, (sx * (l + r) / c).abs(), "L1");
            close(e.imaging.l2, (sx * (l + r) / a).abs(), "L2");
            close3(p.o_er, [0.0, d1, 0.0], "O_er");
            close3(p.f5, [0.0, 0.0, 0.0], "F5");
            close3(p.f6, [0.0, -d1 * t / (1.0 - t), d1 * t / (t - 1.0)], "F6");
            close3(p.j5, [0.0, -r, 0.0], "J5");
            close3(p.j6, [0.0, -r, -(r + d1) * t], "J6");
            close3(p.j6r, [0.0, -tt, -r], "J6r");
            close3(p.fc1, [-h * r / (l + r), 0.0, 0.0], "F_c1");
            // F_c2x corrected (seed correction 4); y, z as printed.
            close3(
                p.fc2,
                [
                    -h * (r - tt) / (l + r - tt),
                    -tt * l / (l + r - tt),
                    -tt * l / (l + r - tt),
                ],
                "F_c2",
            );
            close(e.imaging.h1, (h * r / (l + r)).abs(), "H1");
            close(e.imaging.h2, (h * (r - tt) / (l + r - tt)).abs(), "H2");
            close(
                e.imaging.l3,
                (2f64.sqrt() * tt * l / (l + r - tt)).abs(),
                "L3",
            );
            // L4 with d1 for the seed's d (seed correction 5).
            close(e.imaging.l4, (2f64.sqrt() * d1 * t / (1.0 - t)).abs(), "L4");
            // F_I2 with d1 for the seed's d (seed correction 5).
            close3(
                p.fi2,
                [-h * (dz + r) / (l + r), tt * (dz - l) / (l + r), dz],
                "F_I2",
            );
            // Seed's constraint definitions.
            close(e.constraints.d_l.value, p.j6[2] - p.j[0][2], "d_l");
            close(e.constraints.u_r.value, p.j[3][0], "U_r");
            close(e.constraints.d_w.value, -p.j[2][0], "D_w");
            close(e.strip.length, (r + d1) * t, "|J5J6|");
        }
    }

    /// The seed's printed H_a (seed correction 3) disagrees with its own J3x - J4x.
    #[test]
    fn printed_h_a_is_not_j3x_minus_j4x() {
        let s = Structure::SEED_DEFAULT;
        let (a, b, c, d) = abcd(&s);
        let printed = ((s.l + s.r) * (d / c + b / a)).abs();
        let e = eval(&s);
        assert!((printed - 149.3).abs() < 0.1, "{printed}");
        assert!((e.imaging.h_a - 68.152).abs() < 0.001, "{}", e.imaging.h_a);
    }

    /// The mirror matrix the seed uses (swap y, z) maps O_c to the seed's O_cr; the
    /// printed one (with -1) would not.
    #[test]
    fn mirror_matrix_is_the_y_equals_z_plane() {
        let o_c = V3::new(-50.0, 0.0, 140.0);
        let seed_o_cr = V3::new(-50.0, 140.0, 0.0);
        assert!((reflect(&o_c) - seed_o_cr).norm() < 1e-12);
        let printed = V3::new(o_c.x, -o_c.z, -o_c.y);
        assert!((printed - seed_o_cr).norm() > 1.0);
    }

    /// Values at the seed's sec. 3.3 defaults, by hand from the closed forms
    /// (a = 23.784, b = -4.825, c = -21.322, d = 11.591): every constraint holds and
    /// the strip shows 12 teeth of 3.175 mm.
    #[test]
    fn seed_defaults_satisfy_every_constraint() {
        let e = eval(&Structure::SEED_DEFAULT);
        assert!(e.constraints.all_ok(), "{:?}", e.constraints);
        assert!((e.imaging.l2 - 40.36).abs() < 0.01, "{}", e.imaging.l2);
        assert!((e.imaging.l1 - 45.02).abs() < 0.01, "{}", e.imaging.l1);
        assert!((e.strip.length - 40.19).abs() < 0.01, "{}", e.strip.length);
        assert!((e.imaging.h1 - 15.0).abs() < 1e-9);
        assert!((e.imaging.object_distance - 200.0 / 20f64.to_radians().cos()).abs() < 1e-9);
        assert_eq!(e.strip.whole_teeth, 12);
        assert!(e.feasible());
    }

    /// Fig. 4 (a)-(c): which constraints hold (the seed shows the pictures only, no
    /// verdicts; these are ours, asserted so a change in the model is seen). All five
    /// accessibility constraints hold at all three; (c)'s 20 deg fan gives a 28.2 mm
    /// strip, 8 teeth of 3.175 mm, below the seed's 11.
    #[test]
    fn fig4_constraint_pattern() {
        let a = eval(&Structure::FIG4A);
        let b = eval(&Structure::FIG4B);
        let c = eval(&Structure::FIG4C);
        for e in [&a, &b, &c] {
            assert!(e.constraints.all_ok(), "{:?}", e.constraints);
        }
        assert_eq!(a.strip.whole_teeth, 13);
        assert_eq!(b.strip.whole_teeth, 11);
        assert_eq!(c.strip.whole_teeth, 8);
        assert!(a.feasible() && b.feasible() && !c.feasible());
        assert!((c.strip.length - 28.212).abs() < 1e-3, "{}", c.strip.length);
    }

    #[test]
    fn constraint_logic_flags_the_failing_one() {
        let with = |f: &dyn Fn(&mut Structure)| {
            let mut s = Structure::SEED_DEFAULT;
            f(&mut s);
            let e = eval(&s);
            e.constraints
                .list()
                .iter()
                .filter(|(_, c)| !c.ok)
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
        };
        // Camera near the axis: the strip leaves the trapezoid past J1J4.
        assert_eq!(with(&|s| s.h = 5.0), ["u_r"]);
        // Camera far below: past J2J3, and its ray to J6 clips the end face.
        assert_eq!(with(&|s| s.h = 150.0), ["d_w", "f_i2"]);
        // A wider fan: the strip outgrows J1J4.
        assert_eq!(with(&|s| s.gamma = 32.0), ["d_l"]);
        // A small coupling: the prism's effective region does not enter it.
        assert_eq!(
            with(&|s| {
                s.r = 30.0;
                s.h = 45.0;
                s.dz = 60.0;
            }),
            ["f_c2"]
        );
        // Deep feed, camera close to the end face: the end face occludes J6.
        assert_eq!(
            with(&|s| {
                s.r = 40.0;
                s.dz = 100.0;
                s.h = 60.0;
                s.l = 150.0;
            }),
            ["f_i2"]
        );
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let mut s = Structure::SEED_DEFAULT;
        s.f = -1.0;
        assert!(matches!(
            evaluate(&s, &Requirement::default()),
            Err(DesignError::InvalidParameter { name: "f", .. })
        ));
        let mut s = Structure::SEED_DEFAULT;
        s.gamma = 95.0;
        assert!(evaluate(&s, &Requirement::default()).is_err());
        let req = Requirement {
            pitch: 0.0,
            min_teeth: 11.0,
        };
        assert!(evaluate(&Structure::SEED_DEFAULT, &req).is_err());
    }
}
