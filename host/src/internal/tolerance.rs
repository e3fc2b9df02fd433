//! Verdicts on internal-thread parameters, with the decision rule of
//! [`crate::tolerance`] (ISO 14253-1 guard bands, `U = 2 se`).
//!
//! # The limits and where they come from
//!
//! The seed's Table 3 ("Dimensional tolerance of internal thread parameters") is an
//! image: its numbers are not in the seed's text. The built-in table `api-5b-8rd` uses
//! the API Spec 5B round-thread tolerances as we know them, **not checked against a
//! copy of the standard** (check them against your edition before signing parts off;
//! `--limits FILE` takes your own):
//!
//! | parameter | nominal (8 TPI, 1:16) | tolerance | limits used |
//! |---|---|---|---|
//! | lead per inch | 1 in | ±0.003 in | pitch `P (1 ± 0.003)` |
//! | cumulative lead | over the thread length | ±0.006 in | lead over N threads `N P ± 0.1524 mm` |
//! | taper on diameter | 0.0625 in/in | +0.0030 / -0.0015 in/in | 61.0 .. 65.5 mm/m |
//! | thread height | 0.07125 in | +0.002 / -0.004 in | 1.70815 .. 1.86055 mm |

use super::profile::{InternalMeasurement, Parameters};
use crate::tolerance::{Limits, Measured, ParamVerdict, Status, Verdict, decide};
use serde::Deserialize;

/// mm per inch.
const MM_PER_IN: f64 = 25.4;

/// Limits of the four judged parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct InternalLimits {
    /// Table name.
    pub name: String,
    /// Where the numbers come from.
    pub source: String,
    /// Pitch (mm).
    pub pitch_mm: Limits,
    /// Lead over the measurement's `lead_threads` (mm), as a deviation from nominal
    /// (mm): `min`/`max` apply to `lead - N P_nominal`.
    pub lead_deviation_mm: Limits,
    /// Taper (mm/m).
    pub taper_mm_per_m: Limits,
    /// Tooth height (mm).
    pub tooth_height_mm: Limits,
}

impl InternalLimits {
    /// The built-in API 5B 8-round table (module doc).
    pub fn api_5b_8rd() -> InternalLimits {
        let p = MM_PER_IN / 8.0;
        let h = 0.07125 * MM_PER_IN;
        InternalLimits {
            name: "api-5b-8rd".into(),
            source: "API Spec 5B 8-round tubing coupling (box) thread tolerances as recalled, \
                     not checked against the standard; seed 001 Table 3 prints no numbers in \
                     its text"
                .into(),
            pitch_mm: Limits {
                nominal: Some(p),
                ..Limits::range(p * (1.0 - 0.003), p * (1.0 + 0.003))
            },
            lead_deviation_mm: Limits {
                nominal: Some(0.0),
                ..Limits::range(-0.006 * MM_PER_IN, 0.006 * MM_PER_IN)
            },
            taper_mm_per_m: Limits {
                nominal: Some(62.5),
                ..Limits::range((0.0625 - 0.0015) * 1000.0, (0.0625 + 0.0030) * 1000.0)
            },
            tooth_height_mm: Limits {
                nominal: Some(h),
                ..Limits::range(h - 0.004 * MM_PER_IN, h + 0.002 * MM_PER_IN)
            },
        }
    }

    /// A user table (JSON): `{"name": .., "pitch_mm": [min, max], "taper_mm_per_m":
    /// [min, max], "tooth_height_mm": [min, max], "lead_deviation_mm": [min, max]}`,
    /// every limit optional (absent: not judged), `pitch_mm` nominal = its middle.
    pub fn from_json_str(text: &str) -> Result<InternalLimits, String> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            name: Option<String>,
            source: Option<String>,
            pitch_mm: Option<[f64; 2]>,
            lead_deviation_mm: Option<[f64; 2]>,
            taper_mm_per_m: Option<[f64; 2]>,
            tooth_height_mm: Option<[f64; 2]>,
        }
        let f: File = serde_json::from_str(text).map_err(|e| format!("limits file: {e}"))?;
        let lim = |key: &str, v: Option<[f64; 2]>| -> Result<Limits, String> {
            match v {
                None => Ok(Limits::default()),
                Some([a, b]) if a.is_finite() && b.is_finite() && a <= b => Ok(Limits {
                    nominal: Some(0.5 * (a + b)),
                    ..Limits::range(a, b)
                }),
                Some(_) => Err(format!(
                    "limits file: `{key}` must be [min, max], min <= max"
                )),
            }
        };
        Ok(InternalLimits {
            name: f.name.unwrap_or_else(|| "user limits".into()),
            source: f.source.unwrap_or_else(|| "user limits file".into()),
            pitch_mm: lim("pitch_mm", f.pitch_mm)?,
            lead_deviation_mm: lim("lead_deviation_mm", f.lead_deviation_mm)?,
            taper_mm_per_m: lim("taper_mm_per_m", f.taper_mm_per_m)?,
            tooth_height_mm: lim("tooth_height_mm", f.tooth_height_mm)?,
        })
    }

    /// The verdict on a measurement (`U = 2 u` on each parameter: the combined standard
    /// uncertainty, [`super::uncertainty`]).
    pub fn verdict(&self, m: &InternalMeasurement) -> Verdict {
        self.verdict_of(&m.parameters())
    }

    /// The verdict on a frame's or a combination's figures (`U = 2 u`).
    pub fn verdict_of(&self, m: &Parameters) -> Verdict {
        let nominal_pitch = self.pitch_mm.nominal.unwrap_or(m.pitch_mm);
        let lead_dev = m.lead_mm - f64::from(m.lead_threads) * nominal_pitch;
        let rows: [(&'static str, &Limits, f64, f64); 4] = [
            ("pitch_mm", &self.pitch_mm, m.pitch_mm, m.pitch_se_mm),
            (
                "lead_deviation_mm",
                &self.lead_deviation_mm,
                lead_dev,
                m.lead_se_mm,
            ),
            (
                "taper_mm_per_m",
                &self.taper_mm_per_m,
                m.taper_mm_per_m,
                m.taper_se_mm_per_m,
            ),
            (
                "tooth_height_mm",
                &self.tooth_height_mm,
                m.tooth_height_mm,
                m.tooth_height_u_mm(),
            ),
        ];
        let parameters: Vec<ParamVerdict> = rows
            .iter()
            .filter(|(_, l, _, _)| l.is_toleranced())
            .map(|&(key, l, value, u)| {
                let meas = Measured {
                    value,
                    uncertainty: Some(2.0 * u),
                };
                let (status, reason) = decide(Some(meas), l);
                ParamVerdict {
                    parameter: key,
                    value: Some(value),
                    uncertainty: Some(2.0 * u),
                    system_uncertainty: 0.0,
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
            standard: self.name.clone(),
            overall,
            parameters,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_api_table_brackets_the_nominal_thread_and_user_files_parse() {
        let t = InternalLimits::api_5b_8rd();
        let inside = |l: &Limits, v: f64| l.min.unwrap() < v && v < l.max.unwrap();
        assert!(inside(&t.pitch_mm, 3.175));
        assert!(inside(&t.taper_mm_per_m, 62.5));
        assert!(inside(&t.tooth_height_mm, 1.80975));
        assert!((t.tooth_height_mm.max.unwrap() - 1.86055).abs() < 1e-9);
        let u = InternalLimits::from_json_str(r#"{"pitch_mm": [3.17, 3.18]}"#).unwrap();
        assert!(u.pitch_mm.is_toleranced() && !u.taper_mm_per_m.is_toleranced());
        assert!(InternalLimits::from_json_str(r#"{"pitch_mm": [3.18, 3.17]}"#).is_err());
        assert!(InternalLimits::from_json_str(r#"{"pich_mm": [1, 2]}"#).is_err());
    }
}
