//! `threadcam verify`: statistics of repeated gauge-block measurements (seed 000
//! Table 3).
//!
//! Per block (rows grouped by kind and nominal, in order of first appearance):
//! n, mean, sigma with n - 1, u_A = sigma / sqrt(n) (type-A standard uncertainty of
//! the mean), the largest deviation |x - nominal|, and the mean's deviation.
//!
//! MPEE statement. The seed states `(30 + L/10) um` for lengths and `60''` for angles
//! without saying how; its numbers fit a bound on the blocks' **mean** deviations
//! (29, 30, 31 um at 5, 8, 20 mm; all below 30 + L/10), not on single readings (one
//! 5 mm reading is 235 um off). We state, per [`MpeeBasis`], the line `A + L/K`
//! that bounds every block's error E(L): slope b from a least-squares fit of E on L
//! (clamped to >= 0), K = floor(1/b) (no L term when b = 0 or K > 10^6), then
//! A = ceil(max(E - L/K)) in whole um. Angles: A = ceil(max E) in whole arc-seconds.
//!
//! Gauge pins (kind `pin`, issue 17 item 5: a diameter, mm) work like lengths: their
//! blocks enter the same `A + L/K` line with L the pin's diameter. Thread plug gauges
//! (kind `plug`: the measured pitch diameter against the certified d2, mm) are a
//! thread parameter, not a length between faces: their bound is stated on its own,
//! `plug` = ceil(max E) in whole um.

use serde::Serialize;

/// Which error the MPEE statement bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MpeeBasis {
    /// |mean - nominal| per block (what the seed's statement bounds).
    #[default]
    Mean,
    /// The largest single deviation per block.
    Max,
}

impl std::str::FromStr for MpeeBasis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mean" => Ok(MpeeBasis::Mean),
            "max" => Ok(MpeeBasis::Max),
            _ => Err(format!("`{s}`: expected mean or max")),
        }
    }
}

/// Why a CSV was rejected (bad input).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VerifyError {
    /// A line is malformed.
    #[error("line {line}: {reason}")]
    Line {
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// No data rows.
    #[error("no measurements (rows kind,nominal,measured[,position])")]
    Empty,
}

/// A block's kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Length, mm.
    Length,
    /// Angle, degrees.
    Angle,
}

/// Which gauge a row measured (the CSV's kind: `length`/`angle` are blocks).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Gauge {
    /// A gauge block (length or angle).
    #[default]
    Block,
    /// A gauge pin: its diameter, a length (kind [`Kind::Length`]).
    Pin,
    /// A thread plug gauge: its pitch diameter, mm (kind [`Kind::Length`]).
    Plug,
}

impl Gauge {
    /// The CSV kind of a row of this gauge and kind.
    pub fn csv_kind(self, kind: Kind) -> &'static str {
        match (self, kind) {
            (Gauge::Pin, _) => "pin",
            (Gauge::Plug, _) => "plug",
            (Gauge::Block, Kind::Length) => "length",
            (Gauge::Block, Kind::Angle) => "angle",
        }
    }
}

/// One measurement row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Kind.
    pub kind: Kind,
    /// Which gauge (a block, a pin, a plug).
    pub gauge: Gauge,
    /// Nominal value (mm or deg).
    pub nominal: f64,
    /// Measured value (mm or deg).
    pub measured: f64,
    /// Position label, if given.
    pub position: Option<String>,
}

/// Largest length (nominal or measured) a row may give, mm: 10 m, beyond any gauge.
pub const MAX_LENGTH_MM: f64 = 1e4;
/// Largest angle a row may give, deg.
pub const MAX_ANGLE_DEG: f64 = 360.0;

/// Parses `kind,nominal,measured[,position]` rows (kind `length`, `angle`, `pin` or
/// `plug`); a first line that does not start with a kind is a header; blank lines and `#` comments are skipped.
pub fn parse_csv(text: &str) -> Result<Vec<Row>, VerifyError> {
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let (kind, gauge) = match f.first().map(|s| s.to_ascii_lowercase()) {
            Some(k) if k == "length" => (Kind::Length, Gauge::Block),
            Some(k) if k == "angle" => (Kind::Angle, Gauge::Block),
            Some(k) if k == "pin" => (Kind::Length, Gauge::Pin),
            Some(k) if k == "plug" => (Kind::Length, Gauge::Plug),
            _ if rows.is_empty() && i == 0 => continue,
            Some(k) => {
                return Err(VerifyError::Line {
                    line: i + 1,
                    reason: format!("kind `{k}` is not length, angle, pin or plug"),
                });
            }
            None => continue,
        };
        if !(3..=4).contains(&f.len()) {
            return Err(VerifyError::Line {
                line: i + 1,
                reason: format!(
                    "{} fields, expected kind,nominal,measured[,position]",
                    f.len()
                ),
            });
        }
        let num = |k: usize, what: &str| -> Result<f64, VerifyError> {
            f.get(k)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .ok_or_else(|| VerifyError::Line {
                    line: i + 1,
                    reason: format!(
                        "{what} `{}` is not a finite number",
                        f.get(k).unwrap_or(&"")
                    ),
                })
        };
        let nominal = num(1, "nominal")?;
        let measured = num(2, "measured")?;
        let (limit, unit) = match kind {
            Kind::Length => (MAX_LENGTH_MM, "mm"),
            Kind::Angle => (MAX_ANGLE_DEG, "deg"),
        };
        if !(nominal > 0.0 && nominal <= limit) {
            return Err(VerifyError::Line {
                line: i + 1,
                reason: format!("nominal {nominal} must be within (0, {limit}] {unit}"),
            });
        }
        if !(0.0..=limit).contains(&measured) {
            return Err(VerifyError::Line {
                line: i + 1,
                reason: format!("measured {measured} must be within [0, {limit}] {unit}"),
            });
        }
        // `20,0001` written with a decimal comma splits into measured `20` and
        // position `0001`: refuse rather than read 20.0. A position of digits after
        // an integer measurement is taken for decimals when it has a leading zero or
        // three digits or more (`75,4` stays measured 75 at position 4).
        if let (Some(m), Some(p)) = (f.get(2), f.get(3))
            && !m.contains(['.', 'e', 'E'])
            && !p.is_empty()
            && p.chars().all(|c| c.is_ascii_digit())
            && (p.starts_with('0') || p.len() >= 3)
        {
            return Err(VerifyError::Line {
                line: i + 1,
                reason: format!(
                    "measured `{m}` followed by `{p}`: a decimal comma? write the number with a decimal point (`{m}.{p}`), or give an integer measurement as `{m}.0`"
                ),
            });
        }
        rows.push(Row {
            kind,
            gauge,
            nominal,
            measured,
            position: f.get(3).filter(|s| !s.is_empty()).map(|s| s.to_string()),
        });
    }
    if rows.is_empty() {
        return Err(VerifyError::Empty);
    }
    Ok(rows)
}

/// Statistics of one block.
#[derive(Clone, Debug, Serialize)]
pub struct BlockStats {
    /// Kind.
    pub kind: Kind,
    /// Which gauge.
    pub gauge: Gauge,
    /// Nominal (mm or deg).
    pub nominal: f64,
    /// Measurements.
    pub n: usize,
    /// Mean (mm or deg).
    pub mean: f64,
    /// Standard deviation with n - 1 (mm or deg); `None` (JSON null) for n = 1,
    /// where it is undefined.
    pub sigma: Option<f64>,
    /// sigma / sqrt(n) (mm or deg); `None` for n = 1.
    pub u_a: Option<f64>,
    /// mean - nominal (mm or deg).
    pub mean_deviation: f64,
    /// Largest |x - nominal| (mm or deg).
    pub max_deviation: f64,
    /// Positions seen, in order.
    pub positions: Vec<String>,
}

/// The MPEE statement.
#[derive(Clone, Debug, Serialize)]
pub struct Mpee {
    /// Error basis.
    pub basis: MpeeBasis,
    /// Length: A, um.
    pub length_a_um: Option<f64>,
    /// Length: K (L in mm over K gives um); `None`: no L term.
    pub length_k: Option<f64>,
    /// E.g. "(30 + L/10) um".
    pub length: Option<String>,
    /// Angle bound, arc-seconds.
    pub angle_arcsec: Option<f64>,
    /// E.g. "60''".
    pub angle: Option<String>,
    /// Plug gauges: the pitch-diameter bound, um.
    pub plug_um: Option<f64>,
    /// E.g. "2 um".
    pub plug: Option<String>,
}

/// Per-block statistics. Linear in the rows (issue 18 item 14: a `Vec::contains`
/// over the positions made 10^6 rows take minutes): rows are grouped through a hash
/// map keyed by (kind, gauge, nominal's bits), positions through a hash set.
pub fn block_stats(rows: &[Row]) -> Vec<BlockStats> {
    use std::collections::{HashMap, HashSet};
    let mut index: HashMap<(Kind, Gauge, u64), usize> = HashMap::new();
    type Group<'a> = ((Kind, Gauge, f64), Vec<&'a Row>);
    let mut groups: Vec<Group<'_>> = Vec::new();
    for r in rows {
        // +0.0 and -0.0 are one nominal (nominals are > 0 anyway).
        let key = (r.kind, r.gauge, (r.nominal + 0.0).to_bits());
        let i = *index.entry(key).or_insert_with(|| {
            groups.push(((r.kind, r.gauge, r.nominal), Vec::new()));
            groups.len() - 1
        });
        groups[i].1.push(r);
    }
    groups
        .into_iter()
        .map(|((kind, gauge, nominal), sel)| {
            let n = sel.len();
            let mean = sel.iter().map(|r| r.measured).sum::<f64>() / n as f64;
            let sigma = (n > 1).then(|| {
                (sel.iter().map(|r| (r.measured - mean).powi(2)).sum::<f64>() / (n - 1) as f64)
                    .sqrt()
            });
            let mut seen: HashSet<&str> = HashSet::new();
            let mut positions: Vec<String> = Vec::new();
            for r in &sel {
                if let Some(p) = &r.position
                    && seen.insert(p.as_str())
                {
                    positions.push(p.clone());
                }
            }
            BlockStats {
                kind,
                gauge,
                nominal,
                n,
                mean,
                sigma,
                u_a: sigma.map(|s| s / (n as f64).sqrt()),
                mean_deviation: mean - nominal,
                max_deviation: sel
                    .iter()
                    .map(|r| (r.measured - nominal).abs())
                    .fold(0.0, f64::max),
                positions,
            }
        })
        .collect()
}

/// The MPEE statement (module doc for the rule).
pub fn mpee(blocks: &[BlockStats], basis: MpeeBasis) -> Mpee {
    let err = |b: &BlockStats| match basis {
        MpeeBasis::Mean => b.mean_deviation.abs(),
        MpeeBasis::Max => b.max_deviation,
    };
    let len: Vec<(f64, f64)> = blocks
        .iter()
        .filter(|b| b.kind == Kind::Length && b.gauge != Gauge::Plug)
        .map(|b| (b.nominal, err(b) * 1000.0))
        .collect();
    let (mut a_um, mut k, mut text) = (None, None, None);
    if !len.is_empty() {
        let m = len.len() as f64;
        let lm = len.iter().map(|p| p.0).sum::<f64>() / m;
        let em = len.iter().map(|p| p.1).sum::<f64>() / m;
        let sxx: f64 = len.iter().map(|p| (p.0 - lm).powi(2)).sum();
        let sxy: f64 = len.iter().map(|p| (p.0 - lm) * (p.1 - em)).sum();
        let b = if sxx > 0.0 { (sxy / sxx).max(0.0) } else { 0.0 };
        let kk = if b > 0.0 {
            (1.0 / b).floor()
        } else {
            f64::INFINITY
        };
        let kk = ((1.0..=1e6).contains(&kk)).then_some(kk);
        let slope = kk.map_or(0.0, |v| 1.0 / v);
        let a = len
            .iter()
            .map(|p| p.1 - slope * p.0)
            .fold(f64::NEG_INFINITY, f64::max)
            .max(0.0)
            .ceil();
        a_um = Some(a);
        k = kk;
        text = Some(match kk {
            Some(v) => format!("({a} + L/{v}) um"),
            None => format!("{a} um"),
        });
    }
    let ang: Vec<f64> = blocks
        .iter()
        .filter(|b| b.kind == Kind::Angle)
        .map(|b| err(b) * 3600.0)
        .collect();
    let angle_arcsec = (!ang.is_empty()).then(|| ang.iter().fold(0.0f64, |a, b| a.max(*b)).ceil());
    let plug: Vec<f64> = blocks
        .iter()
        .filter(|b| b.gauge == Gauge::Plug)
        .map(|b| err(b) * 1000.0)
        .collect();
    let plug_um = (!plug.is_empty()).then(|| plug.iter().fold(0.0f64, |a, b| a.max(*b)).ceil());
    Mpee {
        plug_um,
        plug: plug_um.map(|a| format!("{a} um")),
        basis,
        length_a_um: a_um,
        length_k: k,
        length: text,
        angle_arcsec,
        angle: angle_arcsec.map(|a| format!("{a}''")),
    }
}
