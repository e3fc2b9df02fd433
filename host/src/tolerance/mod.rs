//! Tolerances and verdicts (issue 4 item 4): built-in thread tables, user tolerance
//! files (TOML), and the pass / fail / indeterminate decision for each parameter.
//!
//! ```text
//! --standard NAME ─► builtin(NAME) ─┐
//! --tolerances F  ─► Tolerance::load ┴─► Tolerance ─► verdict(values ± U) ─► Verdict
//! ```
//!
//! Decision rule (ISO 14253-1, the guard-band rule every calibration lab uses): with
//! the measured value `x`, its expanded uncertainty `U` (k = 2) and the limits
//! `[lo, hi]`, a parameter **passes** when `lo + U <= x <= hi - U` (conformance is
//! proven), **fails** when `x < lo - U` or `x > hi + U` (non-conformance is proven),
//! and is **indeterminate** otherwise: the uncertainty straddles a limit. A toleranced
//! parameter that was not measured, or has no uncertainty (one tooth), is
//! indeterminate too: nobody can sign a part off on it. Overall: fail if any
//! parameter fails, else indeterminate if any is, else pass.
//!
//! A user file, every key optional except one limit:
//!
//! ```toml
//! name = "drawing 4711 rev B"
//! source = "customer drawing"
//! [limits]
//! major_diameter_mm = [26.624, 26.952]               # [min, max]
//! minor_diameter_mm = { max = 23.835 }                # one-sided
//! pitch_mm = { nominal = 2.54, plus = 0.01, minus = 0.01 }
//! flank_angle_deg = { nominal = 60.0, tol = 1.0 }     # symmetric
//! ```
//!
//! Parameter keys are those of `threadcam measure --json` ([`Param::ALL`]); an
//! unknown key or a limit that is not a finite number is an error naming the key.
//! An optional section gives the measuring system's own expanded uncertainty, which
//! the decision adds (in quadrature) to each frame's fit statistics:
//!
//! ```toml
//! [uncertainty]
//! length_um = 1.5        # k = 2, e.g. from a gauge-block verification
//! angle_deg = 0.03
//! ```
//!
//! Without it the guard band is the fit statistics alone, which on a clean frame are
//! a fraction of a micrometre: the decision then ignores the system's systematic
//! errors (BENCHMARKS.md: up to about 1 um on the minor diameter).

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

mod builtin;
mod judge;

pub use builtin::{builtin, builtin_names};
pub use judge::judge;

/// A toleranced parameter, named by its `threadcam measure --json` key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    /// Pitch, mm.
    PitchMm,
    /// Major diameter, mm.
    MajorDiameterMm,
    /// Minor diameter, mm.
    MinorDiameterMm,
    /// Pitch diameter (standard sense), mm.
    PitchDiameterMm,
    /// (major + minor) / 2, mm.
    EffectiveDiameterMm,
    /// Included flank angle, deg.
    FlankAngleDeg,
    /// Left half angle, deg.
    HalfAngleLeftDeg,
    /// Right half angle, deg.
    HalfAngleRightDeg,
}

impl Param {
    /// Every parameter, in report order.
    pub const ALL: [Param; 8] = [
        Param::PitchMm,
        Param::MajorDiameterMm,
        Param::MinorDiameterMm,
        Param::PitchDiameterMm,
        Param::EffectiveDiameterMm,
        Param::FlankAngleDeg,
        Param::HalfAngleLeftDeg,
        Param::HalfAngleRightDeg,
    ];

    /// The JSON / TOML key.
    pub fn key(self) -> &'static str {
        match self {
            Param::PitchMm => "pitch_mm",
            Param::MajorDiameterMm => "major_diameter_mm",
            Param::MinorDiameterMm => "minor_diameter_mm",
            Param::PitchDiameterMm => "pitch_diameter_mm",
            Param::EffectiveDiameterMm => "effective_diameter_mm",
            Param::FlankAngleDeg => "flank_angle_deg",
            Param::HalfAngleLeftDeg => "half_angle_left_deg",
            Param::HalfAngleRightDeg => "half_angle_right_deg",
        }
    }

    /// Parses a key.
    pub fn from_key(key: &str) -> Option<Param> {
        Param::ALL.into_iter().find(|p| p.key() == key)
    }

    /// Unit of the parameter ("mm" or "deg").
    pub fn unit(self) -> &'static str {
        match self {
            Param::FlankAngleDeg | Param::HalfAngleLeftDeg | Param::HalfAngleRightDeg => "deg",
            _ => "mm",
        }
    }
}

/// Limits of one parameter. At least one of `min`, `max` is set for a toleranced
/// parameter; `nominal` alone is informational (reported, never judged).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Limits {
    /// Lower limit.
    pub min: Option<f64>,
    /// Upper limit.
    pub max: Option<f64>,
    /// Nominal value, if stated.
    pub nominal: Option<f64>,
}

impl Limits {
    /// `[min, max]`.
    pub fn range(min: f64, max: f64) -> Limits {
        Limits {
            min: Some(min),
            max: Some(max),
            nominal: None,
        }
    }

    /// Whether a verdict is made on this parameter.
    pub fn is_toleranced(&self) -> bool {
        self.min.is_some() || self.max.is_some()
    }

    /// Tolerance width `max - min` (two-sided limits only).
    pub fn width(&self) -> Option<f64> {
        Some(self.max? - self.min?)
    }
}

/// A named set of limits.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tolerance {
    /// Name (`--standard` name or the file's `name`).
    pub name: String,
    /// Where the numbers come from.
    pub source: String,
    /// Limits per parameter.
    pub limits: BTreeMap<Param, Limits>,
    /// The measuring system's own expanded uncertainty, added to the fit statistics
    /// for the decision (module doc).
    pub system: SystemUncertainty,
}

/// The measuring system's expanded (k = 2) uncertainty beyond the fit statistics of
/// one frame: calibration, residual edge bias, temperature; e.g. from a gauge-block
/// verification (`threadcam verify`). Zero unless a tolerance file's
/// `[uncertainty]` section or `threadcam measure --system-u-um / --system-u-deg`
/// gives it. Combined in quadrature: `U = sqrt(U_fit^2 + U_system^2)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SystemUncertainty {
    /// For lengths, mm.
    pub length_mm: f64,
    /// For angles, deg.
    pub angle_deg: f64,
}

impl SystemUncertainty {
    /// The part for a parameter's unit.
    pub fn of(&self, p: Param) -> f64 {
        if p.unit() == "deg" {
            self.angle_deg
        } else {
            self.length_mm
        }
    }
}

/// Why a tolerance cannot be used. All are bad input (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum ToleranceError {
    /// No built-in table of that name.
    #[error("unknown standard `{0}` (known: {known})", known = builtin_names().join(", "))]
    UnknownStandard(String),
    /// The file cannot be read.
    #[error("{path}: {reason}")]
    Unreadable {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The file is not valid TOML of the expected shape.
    #[error("{path}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong, naming the key.
        reason: String,
    },
}

// ----- user files -----

impl Tolerance {
    /// Reads a TOML tolerance file (module doc).
    pub fn load(path: &Path) -> Result<Tolerance, ToleranceError> {
        let p = path.display().to_string();
        let text = crate::files::read_to_string(path).map_err(|e| ToleranceError::Unreadable {
            path: p.clone(),
            reason: e.into_io().to_string(),
        })?;
        let default_name = path
            .file_stem()
            .map_or_else(|| p.clone(), |s| s.to_string_lossy().into_owned());
        Tolerance::from_toml_str(&text, &default_name)
            .map_err(|reason| ToleranceError::Invalid { path: p, reason })
    }

    /// Parses a tolerance file's text; `default_name` when it has no `name`.
    pub fn from_toml_str(text: &str, default_name: &str) -> Result<Tolerance, String> {
        // One line: the location (the error's first line) and the cause.
        let doc: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let text = e.to_string();
            let at = text.lines().next().unwrap_or("invalid TOML");
            format!("{at}: {}", e.message().trim())
        })?;
        let mut name = default_name.to_string();
        let mut source = "user tolerance file".to_string();
        let mut limits = BTreeMap::new();
        let mut system = SystemUncertainty::default();
        for (k, v) in &doc {
            match (k.as_str(), v) {
                ("name", toml::Value::String(s)) => name = s.clone(),
                ("source", toml::Value::String(s)) => source = s.clone(),
                ("name" | "source", _) => return Err(format!("`{k}` must be a string")),
                ("limits", toml::Value::Table(t)) => {
                    for (pk, pv) in t {
                        let param = Param::from_key(pk).ok_or_else(|| {
                            format!(
                                "unknown parameter `{pk}` in [limits] (known: {})",
                                Param::ALL.map(Param::key).join(", ")
                            )
                        })?;
                        limits.insert(param, parse_limits(pk, pv)?);
                    }
                }
                ("limits", _) => return Err("`limits` must be a table".into()),
                ("uncertainty", toml::Value::Table(t)) => {
                    for (uk, uv) in t {
                        let x = match uv {
                            toml::Value::Float(f) => *f,
                            toml::Value::Integer(i) => *i as f64,
                            _ => return Err(format!("[uncertainty] `{uk}` must be a number")),
                        };
                        if !(x.is_finite() && x >= 0.0) {
                            return Err(format!("[uncertainty] `{uk}` must be finite and >= 0"));
                        }
                        match uk.as_str() {
                            "length_um" => system.length_mm = x * 1e-3,
                            "angle_deg" => system.angle_deg = x,
                            _ => {
                                return Err(format!(
                                    "unknown key `{uk}` in [uncertainty] (length_um, angle_deg)"
                                ));
                            }
                        }
                    }
                }
                ("uncertainty", _) => return Err("`uncertainty` must be a table".into()),
                _ => {
                    return Err(format!(
                        "unknown key `{k}` (expected name, source, [limits], [uncertainty])"
                    ));
                }
            }
        }
        if !limits.values().any(Limits::is_toleranced) {
            return Err("no limit given: [limits] needs at least one min or max".into());
        }
        Ok(Tolerance {
            name,
            source,
            limits,
            system,
        })
    }

    /// The table as a TOML file (`threadcam tolerances NAME --toml`), which
    /// [`Tolerance::from_toml_str`] reads back unchanged.
    pub fn to_toml(&self) -> String {
        let mut s = format!(
            "name = {}\nsource = {}\n\n[limits]\n",
            toml::Value::String(self.name.clone()),
            toml::Value::String(self.source.clone())
        );
        for (p, l) in &self.limits {
            let mut parts = vec![];
            for (k, v) in [("min", l.min), ("max", l.max), ("nominal", l.nominal)] {
                if let Some(v) = v {
                    parts.push(format!("{k} = {v}"));
                }
            }
            s.push_str(&format!("{} = {{ {} }}\n", p.key(), parts.join(", ")));
        }
        if self.system != SystemUncertainty::default() {
            s.push_str(&format!(
                "\n[uncertainty]\nlength_um = {}\nangle_deg = {}\n",
                self.system.length_mm * 1e3,
                self.system.angle_deg
            ));
        }
        s
    }
}

fn parse_limits(key: &str, v: &toml::Value) -> Result<Limits, String> {
    let num = |name: &str, v: &toml::Value| -> Result<f64, String> {
        let x = match v {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            _ => return Err(format!("`{key}`: {name} must be a number")),
        };
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("`{key}`: {name} must be finite"))
        }
    };
    let l = match v {
        toml::Value::Array(a) => match a.as_slice() {
            [lo, hi] => Limits::range(num("min", lo)?, num("max", hi)?),
            _ => return Err(format!("`{key}`: an array must be [min, max]")),
        },
        toml::Value::Table(t) => {
            let get = |k: &str| t.get(k).map(|v| num(k, v)).transpose();
            let (min, max, nominal) = (get("min")?, get("max")?, get("nominal")?);
            let (plus, minus, tol) = (get("plus")?, get("minus")?, get("tol")?);
            if let Some(bad) = t
                .keys()
                .find(|k| !["min", "max", "nominal", "plus", "minus", "tol"].contains(&k.as_str()))
            {
                return Err(format!(
                    "`{key}`: unknown field `{bad}` (min, max, nominal, plus, minus, tol)"
                ));
            }
            let deviation = |d: Option<f64>| -> Result<Option<f64>, String> {
                match (d.or(tol), nominal) {
                    (Some(d), _) if d < 0.0 => {
                        Err(format!("`{key}`: plus, minus and tol must be >= 0"))
                    }
                    (Some(d), Some(_)) => Ok(Some(d)),
                    (Some(_), None) => Err(format!("`{key}`: plus/minus/tol need a nominal")),
                    (None, _) => Ok(None),
                }
            };
            let (up, down) = (deviation(plus)?, deviation(minus)?);
            if (up.is_some() && max.is_some()) || (down.is_some() && min.is_some()) {
                return Err(format!(
                    "`{key}`: give either min/max or nominal with plus/minus/tol"
                ));
            }
            Limits {
                min: min.or_else(|| Some(nominal? - down?)),
                max: max.or_else(|| Some(nominal? + up?)),
                nominal,
            }
        }
        _ => return Err(format!("`{key}`: expected [min, max] or a table")),
    };
    if let (Some(lo), Some(hi)) = (l.min, l.max)
        && lo > hi
    {
        return Err(format!("`{key}`: min {lo} > max {hi}"));
    }
    Ok(l)
}

// ----- verdicts -----

/// A decision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Conformance proven.
    Pass,
    /// The uncertainty straddles a limit, or the parameter was not measured.
    Indeterminate,
    /// Non-conformance proven.
    Fail,
}

impl Status {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Indeterminate => "indeterminate",
            Status::Fail => "fail",
        }
    }
}

/// The decision on one parameter.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamVerdict {
    /// The parameter's key.
    pub parameter: &'static str,
    /// Measured value (None: not measured).
    pub value: Option<f64>,
    /// Expanded uncertainty used for the decision, k = 2: the fit statistics and the
    /// system's part combined.
    pub uncertainty: Option<f64>,
    /// The system's part of it ([`SystemUncertainty`]).
    pub system_uncertainty: f64,
    /// Lower limit.
    pub min: Option<f64>,
    /// Upper limit.
    pub max: Option<f64>,
    /// The decision.
    pub status: Status,
    /// Why, when not a plain pass.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// The verdict on one measured thread.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// The tolerance's name.
    pub standard: String,
    /// Overall decision.
    pub overall: Status,
    /// Per toleranced parameter.
    pub parameters: Vec<ParamVerdict>,
}

/// A measured value with its expanded (k = 2) uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Value.
    pub value: f64,
    /// Expanded uncertainty (None: unknown).
    pub uncertainty: Option<f64>,
}

/// Decides one parameter (module doc for the rule).
pub fn decide(m: Option<Measured>, l: &Limits) -> (Status, Option<String>) {
    let Some(m) = m.filter(|m| m.value.is_finite()) else {
        return (Status::Indeterminate, Some("not measured".into()));
    };
    let (lo, hi) = (
        l.min.unwrap_or(f64::NEG_INFINITY),
        l.max.unwrap_or(f64::INFINITY),
    );
    let Some(u) = m.uncertainty.filter(|u| u.is_finite() && *u >= 0.0) else {
        if m.value < lo || m.value > hi {
            return (
                Status::Indeterminate,
                Some("outside the limits, but no uncertainty to prove it".into()),
            );
        }
        return (
            Status::Indeterminate,
            Some("no uncertainty (too few teeth)".into()),
        );
    };
    if m.value < lo - u || m.value > hi + u {
        let which = if m.value < lo {
            "below min"
        } else {
            "above max"
        };
        (Status::Fail, Some(format!("{which} by more than U")))
    } else if m.value >= lo + u && m.value <= hi - u {
        (Status::Pass, None)
    } else {
        (
            Status::Indeterminate,
            Some("the uncertainty interval straddles a limit".into()),
        )
    }
}

/// The verdict on measured values (`values(param)`) against `tol`.
pub fn verdict(tol: &Tolerance, values: impl Fn(Param) -> Option<Measured>) -> Verdict {
    let parameters: Vec<ParamVerdict> = tol
        .limits
        .iter()
        .filter(|(_, l)| l.is_toleranced())
        .map(|(&p, l)| {
            let sys = tol.system.of(p);
            let m = values(p).map(|m| Measured {
                value: m.value,
                uncertainty: m.uncertainty.map(|u| u.hypot(sys)),
            });
            let (status, reason) = decide(m, l);
            ParamVerdict {
                parameter: p.key(),
                value: m.map(|m| m.value),
                uncertainty: m.and_then(|m| m.uncertainty),
                system_uncertainty: sys,
                min: l.min,
                max: l.max,
                status,
                reason,
            }
        })
        .collect();
    let overall = parameters
        .iter()
        .map(|p| p.status)
        .max()
        .unwrap_or(Status::Indeterminate);
    Verdict {
        standard: tol.name.clone(),
        overall,
        parameters,
    }
}

#[cfg(test)]
mod tests {
    use super::builtin::{api_pin, seed_table};
    use super::*;

    #[test]
    fn the_derived_rule_reproduces_the_seeds_api_table() {
        let rule = api_pin(1.0625);
        let seed = seed_table();
        for (p, s) in &seed {
            let r = &rule[p];
            for (a, b) in [(r.min, s.min), (r.max, s.max)] {
                match (a, b) {
                    (Some(a), Some(b)) => {
                        assert!((a - b).abs() <= 1.0e-3, "{}: {a} vs {b}", p.key())
                    }
                    (None, None) => {}
                    _ => panic!("{}: limits differ in kind", p.key()),
                }
            }
        }
    }

    #[test]
    fn every_builtin_is_ordered_and_sized() {
        let mut last_major = 0.0;
        for name in builtin_names() {
            let t = builtin(name).unwrap();
            let major = t.limits[&Param::MajorDiameterMm];
            let pd = t.limits[&Param::PitchDiameterMm];
            let minor = t.limits[&Param::MinorDiameterMm].max.unwrap();
            assert!(major.min.unwrap() > last_major, "{name}");
            last_major = major.min.unwrap();
            assert!(
                pd.max.unwrap() < major.min.unwrap() && minor < pd.min.unwrap(),
                "{name}"
            );
            // The round-trip through TOML keeps every number.
            let back = Tolerance::from_toml_str(&t.to_toml(), "x").unwrap();
            assert_eq!(back, t, "{name}");
        }
        assert!(matches!(
            builtin("api-11b-2"),
            Err(ToleranceError::UnknownStandard(_))
        ));
    }

    #[test]
    fn user_files_all_forms_and_errors() {
        let t = Tolerance::from_toml_str(
            "[limits]\nmajor_diameter_mm = [1, 2]\nminor_diameter_mm = { max = 0.5 }\n\
             pitch_mm = { nominal = 2.54, plus = 0.01, minus = 0.02 }\n\
             flank_angle_deg = { nominal = 60, tol = 1.5 }\n",
            "f",
        )
        .unwrap();
        assert_eq!(t.name, "f");
        assert_eq!(t.limits[&Param::MajorDiameterMm], Limits::range(1.0, 2.0));
        assert_eq!(t.limits[&Param::MinorDiameterMm].max, Some(0.5));
        let p = t.limits[&Param::PitchMm];
        assert!((p.min.unwrap() - 2.52).abs() < 1e-12 && (p.max.unwrap() - 2.55).abs() < 1e-12);
        assert_eq!(t.limits[&Param::FlankAngleDeg].min, Some(58.5));
        for (bad, what) in [
            (
                "[limits]\nmajor_diamter_mm = [1, 2]",
                "unknown parameter `major_diamter_mm`",
            ),
            ("[limits]\nmajor_diameter_mm = [2, 1]", "min 2 > max 1"),
            ("[limits]\nmajor_diameter_mm = [1]", "[min, max]"),
            (
                "[limits]\nmajor_diameter_mm = { min = \"a\" }",
                "must be a number",
            ),
            ("[limits]\npitch_mm = { plus = 0.1 }", "need a nominal"),
            ("[limits]\npitch_mm = { nominal = 2.54 }", "no limit"),
            ("[limits]\npitch_mm = { nominal = 2.54, tol = -1 }", ">= 0"),
            (
                "[limits]\npitch_mm = { min = 1, nominal = 2, minus = 1 }",
                "either",
            ),
            ("[limits]\npitch_mm = { mni = 1 }", "unknown field `mni`"),
            ("limit = 3", "unknown key `limit`"),
            ("[limits]\nx = nan", "unknown parameter"),
            ("[limits]\npitch_mm = [nan, 1]", "finite"),
            ("[[", "TOML"),
        ] {
            let e = Tolerance::from_toml_str(bad, "f").unwrap_err();
            assert!(
                e.contains(what) || (what == "TOML" && !e.is_empty()),
                "{bad:?}: {e}"
            );
        }
    }

    #[test]
    fn the_guard_band_rule() {
        let l = Limits::range(10.0, 11.0);
        let m = |v, u| {
            Some(Measured {
                value: v,
                uncertainty: Some(u),
            })
        };
        assert_eq!(decide(m(10.5, 0.1), &l).0, Status::Pass);
        assert_eq!(decide(m(10.1, 0.1), &l).0, Status::Pass);
        assert_eq!(decide(m(10.05, 0.1), &l).0, Status::Indeterminate);
        assert_eq!(decide(m(9.95, 0.1), &l).0, Status::Indeterminate);
        assert_eq!(decide(m(9.85, 0.1), &l).0, Status::Fail);
        assert_eq!(decide(m(11.2, 0.1), &l).0, Status::Fail);
        assert_eq!(decide(None, &l).0, Status::Indeterminate);
        let no_u = Some(Measured {
            value: 10.5,
            uncertainty: None,
        });
        assert_eq!(decide(no_u, &l).0, Status::Indeterminate);
        // One-sided.
        let max_only = Limits {
            max: Some(1.0),
            ..Limits::default()
        };
        assert_eq!(decide(m(-100.0, 0.1), &max_only).0, Status::Pass);
        // Overall: the worst.
        let tol = Tolerance {
            name: "t".into(),
            source: String::new(),
            limits: BTreeMap::from([
                (Param::PitchMm, Limits::range(1.0, 2.0)),
                (Param::MajorDiameterMm, Limits::range(1.0, 2.0)),
            ]),
            system: SystemUncertainty::default(),
        };
        let v = verdict(&tol, |p| match p {
            Param::PitchMm => m(1.5, 0.01),
            _ => m(2.5, 0.01),
        });
        assert_eq!(v.overall, Status::Fail);
        let v = verdict(&tol, |_| m(1.5, 0.01));
        assert_eq!(v.overall, Status::Pass);
        // The system's uncertainty widens the guard band: 1.95 +- 0.01 passes,
        // 1.95 +- hypot(0.01, 0.1) straddles the limit.
        let v = verdict(&tol, |_| m(1.95, 0.01));
        assert_eq!(v.overall, Status::Pass);
        let wide = Tolerance {
            system: SystemUncertainty {
                length_mm: 0.1,
                angle_deg: 0.0,
            },
            ..tol.clone()
        };
        let v = verdict(&wide, |_| m(1.95, 0.01));
        assert_eq!(v.overall, Status::Indeterminate);
        assert!((v.parameters[0].uncertainty.unwrap() - 0.01f64.hypot(0.1)).abs() < 1e-15);
        // Read from a file, and written back.
        let t = Tolerance::from_toml_str(
            "[limits]\npitch_mm = [1, 2]\n[uncertainty]\nlength_um = 1.5\nangle_deg = 0.03\n",
            "u",
        )
        .unwrap();
        assert_eq!(
            t.system,
            SystemUncertainty {
                length_mm: 1.5e-3,
                angle_deg: 0.03
            }
        );
        assert_eq!(Tolerance::from_toml_str(&t.to_toml(), "u").unwrap(), t);
        for bad in [
            "[uncertainty]\nlength_um = -1",
            "[uncertainty]\nlenght_um = 1",
            "uncertainty = 1",
        ] {
            assert!(
                Tolerance::from_toml_str(&format!("[limits]\npitch_mm = [1, 2]\n{bad}"), "u")
                    .is_err(),
                "{bad}"
            );
        }
    }
}
