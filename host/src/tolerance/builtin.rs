//! The built-in tolerance tables: the API 11B sucker-rod pins and the seed's own table
//! (module doc of [`super`] for how they are used).

use super::{Limits, Param, SystemUncertainty, Tolerance, ToleranceError};
use std::collections::BTreeMap;

const MM_PER_IN: f64 = 25.4;
/// Pitch of the API sucker-rod pin threads: 10 threads per inch, in.
const API_PITCH_IN: f64 = 0.1;
/// Allowance (max major below basic) of the seed's API table, in: its 26.952 mm max
/// major of the 1-1/16 pin is 1.0625 - 0.0014 in (ASME B1.1 class 2A would give
/// 0.3 Td2 = 0.0019 in).
const API_ALLOWANCE_IN: f64 = 0.0014;
/// The seed's included-angle limits for the sucker rod, deg (seed 000 Table 1).
const API_ANGLE_DEG: (f64, f64) = (59.5, 61.5);

/// Limits of a 10 TPI UNR external thread of nominal size `d_in` by the rule the
/// seed's API 11B table follows (checked in the tests: it reproduces that table to
/// 1 um): ASME B1.1 class 2A tolerances — pitch diameter
/// `Td2 = 0.0015 D^(1/3) + 0.0015 sqrt(9P) + 0.015 P^(2/3)`, major `Td = 0.060 P^(2/3)`,
/// unrounded (rounding them to 0.0001 in, as B1.1's printed tables do, moves the seed's
/// minimum pitch diameter 1.3 um further away) — below basic by the API allowance,
/// UNR maximum minor diameter `max PD - 0.577350 P`.
pub(super) fn api_pin(d_in: f64) -> BTreeMap<Param, Limits> {
    let p = API_PITCH_IN;
    let td2 = 0.0015 * d_in.cbrt() + 0.0015 * (9.0 * p).sqrt() + 0.015 * p.powf(2.0 / 3.0);
    let td = 0.060 * p.powf(2.0 / 3.0);
    let major_max = d_in - API_ALLOWANCE_IN;
    let pd_max = d_in - 0.649_519 * p - API_ALLOWANCE_IN;
    let minor_max = pd_max - 0.577_350 * p;
    let mm = |x: f64| x * MM_PER_IN;
    BTreeMap::from([
        (
            Param::PitchMm,
            Limits {
                nominal: Some(mm(p)),
                ..Limits::default()
            },
        ),
        (
            Param::MajorDiameterMm,
            Limits::range(mm(major_max - td), mm(major_max)),
        ),
        (
            Param::PitchDiameterMm,
            Limits::range(mm(pd_max - td2), mm(pd_max)),
        ),
        (
            Param::MinorDiameterMm,
            Limits {
                max: Some(mm(minor_max)),
                ..Limits::default()
            },
        ),
        (
            Param::FlankAngleDeg,
            Limits {
                nominal: Some(60.0),
                ..Limits::range(API_ANGLE_DEG.0, API_ANGLE_DEG.1)
            },
        ),
    ])
}

/// The built-in tables: `(name, rod size, pin size, pin nominal size in inches)`.
const API_PINS: [(&str, &str, &str, f64); 5] = [
    ("api-11b-15/16", "5/8 in", "15/16", 0.9375),
    ("api-11b-1-1/16", "3/4 in", "1-1/16", 1.0625),
    ("api-11b-1-3/16", "7/8 in", "1-3/16", 1.1875),
    ("api-11b-1-3/8", "1 in", "1-3/8", 1.375),
    ("api-11b-1-9/16", "1-1/8 in", "1-9/16", 1.5625),
];

/// The seed's own table for the 1-1/16 pin (seed 000 Table 1), used verbatim.
pub(super) fn seed_table() -> BTreeMap<Param, Limits> {
    BTreeMap::from([
        (
            Param::PitchMm,
            Limits {
                nominal: Some(2.54),
                ..Limits::default()
            },
        ),
        (Param::MajorDiameterMm, Limits::range(26.624, 26.952)),
        (Param::PitchDiameterMm, Limits::range(25.146, 25.303)),
        (
            Param::MinorDiameterMm,
            Limits {
                max: Some(23.835),
                ..Limits::default()
            },
        ),
        (
            Param::FlankAngleDeg,
            Limits {
                nominal: Some(60.0),
                ..Limits::range(API_ANGLE_DEG.0, API_ANGLE_DEG.1)
            },
        ),
    ])
}

/// Names of the built-in tables.
pub fn builtin_names() -> Vec<&'static str> {
    API_PINS.iter().map(|p| p.0).collect()
}

/// A built-in table by name.
pub fn builtin(name: &str) -> Result<Tolerance, ToleranceError> {
    let &(n, rod, size, d) = API_PINS
        .iter()
        .find(|p| p.0 == name)
        .ok_or_else(|| ToleranceError::UnknownStandard(name.to_string()))?;
    Ok(if n == "api-11b-1-1/16" {
        Tolerance {
            name: n.into(),
            source: format!(
                "{rod} sucker rod pin, 1-1/16-10 UNR-2A (API Spec 11B), the values of seed 000 \
                 Table 1 verbatim; pitch nominal only"
            ),
            limits: seed_table(),
            system: SystemUncertainty::default(),
        }
    } else {
        Tolerance {
            name: n.into(),
            source: format!(
                "{rod} sucker rod pin, {size}-10 UNR (API Spec 11B size): DERIVED, not API's \
                 table (not public): ASME B1.1 class 2A tolerance formulas with the 0.0014 in \
                 allowance of the seed's API table, which this rule reproduces to 1 um; angle \
                 59.5-61.5 deg as the seed's; pitch nominal only. Check against API Spec 11B \
                 before signing parts off"
            ),
            limits: api_pin(d),
            system: SystemUncertainty::default(),
        }
    })
}
