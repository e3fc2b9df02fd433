//! Sensitivity of every imaging parameter to every structural parameter (seed Table 1,
//! the slopes of Fig. 5): central differences
//! `S = (Y(p + δ) - Y(p - δ)) / 2δ`, one parameter at a time, the others at the
//! evaluated structure. Units: mm per mm, or mm per degree for phi and gamma (teeth per
//! unit for the tooth count). The truncation error of the central difference is
//! O(δ²) times the third derivative; with the default steps (0.01 mm, 0.01 deg) it is
//! far below the printed digits at every Fig. 4 configuration.
//!
//! The absolute values (|H_a|, ...) and the floor of the tooth count are not used:
//! rows are the real-valued quantities of [`Output`], so no slope is lost to `abs` at
//! a sign change. A parameter whose ± step leaves the model's domain gets `None`.

use super::model::{Output, evaluate};
use super::{Param, Requirement, Structure};
use serde::Serialize;

/// The finite-difference steps.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Steps {
    /// Step for lengths, mm.
    pub mm: f64,
    /// Step for angles, degrees.
    pub deg: f64,
}

impl Default for Steps {
    fn default() -> Self {
        Steps {
            mm: 0.01,
            deg: 0.01,
        }
    }
}

impl Steps {
    /// The step for one parameter, in its unit.
    pub fn of(&self, p: Param) -> f64 {
        if p.is_angle() { self.deg } else { self.mm }
    }
}

/// One row: an output's sensitivity to each parameter (Fig. 5 order).
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The output.
    pub output: Output,
    /// Its unit.
    pub unit: &'static str,
    /// Its value at the structure.
    pub value: f64,
    /// d output / d parameter, per unit of the parameter, in [`Param::ALL`] order.
    pub per_unit: Vec<Option<f64>>,
}

/// The table.
#[derive(Clone, Debug, Serialize)]
pub struct SensitivityTable {
    /// Method: always "central difference".
    pub method: &'static str,
    /// The steps.
    pub steps: Steps,
    /// Column parameters.
    pub params: Vec<Param>,
    /// Column units ("mm" or "deg").
    pub param_units: Vec<&'static str>,
    /// One row per output.
    pub rows: Vec<Row>,
}

impl SensitivityTable {
    /// The sensitivity of `o` to `p`.
    pub fn get(&self, o: Output, p: Param) -> Option<f64> {
        let i = self.params.iter().position(|&q| q == p)?;
        self.rows
            .iter()
            .find(|r| r.output == o)
            .and_then(|r| r.per_unit.get(i).copied().flatten())
    }
}

/// The output values of the model, signed: imaging sizes are `abs` in the model; the
/// sensitivity of a size is that of its magnitude, which is what the seed plots.
fn outputs(s: &Structure, req: &Requirement) -> Option<Vec<f64>> {
    let e = evaluate(s, req).ok()?;
    Some(Output::ALL.iter().map(|&o| e.output(o)).collect())
}

/// Builds the table at `s`. Errors only when `s` itself cannot be evaluated.
pub fn table(
    s: &Structure,
    req: &Requirement,
    steps: &Steps,
) -> Result<SensitivityTable, super::DesignError> {
    let base = evaluate(s, req)?;
    let mut columns: Vec<Option<Vec<f64>>> = Vec::new();
    for p in Param::ALL {
        let dh = steps.of(p);
        let mut plus = *s;
        plus.set(p, s.get(p) + dh);
        let mut minus = *s;
        minus.set(p, s.get(p) - dh);
        let col = match (outputs(&plus, req), outputs(&minus, req)) {
            (Some(a), Some(b)) => Some(
                a.iter()
                    .zip(&b)
                    .map(|(x, y)| (x - y) / (2.0 * dh))
                    .collect(),
            ),
            _ => None,
        };
        columns.push(col);
    }
    let rows = Output::ALL
        .iter()
        .enumerate()
        .map(|(i, &o)| Row {
            output: o,
            unit: o.unit(),
            value: base.output(o),
            per_unit: columns
                .iter()
                .map(|c| c.as_ref().and_then(|v| v.get(i).copied()))
                .collect(),
        })
        .collect();
    Ok(SensitivityTable {
        method: "central difference",
        steps: *steps,
        params: Param::ALL.to_vec(),
        param_units: Param::ALL.iter().map(|p| p.unit()).collect(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::model::abcd;

    fn tab(s: &Structure) -> SensitivityTable {
        table(s, &Requirement::default(), &Steps::default()).unwrap()
    }

    /// Seed Table 1's "red" cells: imaging parameters that a structural parameter does
    /// not affect. From the closed forms: H_a, L1, L2 do not depend on d1, gamma, dz,
    /// L1 and L2 not on h, H_a not on h or Sx; H1 only on h, l, r; L4 only on d1,
    /// gamma; U_r and D_w not on d1, gamma, Sx, dz; d_l not on h, dz; F_m not on phi, f,
    /// Sx, Sy; nothing but F_m depends on dz.
    #[test]
    fn zero_pattern_matches_the_closed_forms() {
        use Output::*;
        use Param::*;
        let zeros: &[(Output, &[Param])] = &[
            (HA, &[H, D1, Gamma, Sx, Dz]),
            (L1, &[H, D1, Gamma, Dz]),
            (L2, &[H, D1, Gamma, Dz]),
            (H1, &[Phi, D1, Gamma, F, Sx, Sy, Dz]),
            (H2, &[Phi, F, Sx, Sy, Dz]),
            (L3, &[H, Phi, F, Sx, Sy, Dz]),
            (L4, &[H, L, Phi, F, Sx, Sy, R, Dz]),
            (Dl, &[H, Dz]),
            (Ur, &[D1, Gamma, Sx, Dz]),
            (Dw, &[D1, Gamma, Sx, Dz]),
            (Fc2, &[Phi, F, Sx, Sy, Dz]),
            (Fm, &[Phi, F, Sx, Sy]),
        ];
        for s in [Structure::SEED_DEFAULT, Structure::FIG4B] {
            let t = tab(&s);
            for (o, ps) in zeros {
                for p in Param::ALL {
                    let v = t.get(*o, p).unwrap();
                    if ps.contains(&p) {
                        assert!(v.abs() < 1e-8, "{o:?}/{p:?} = {v}");
                    } else {
                        assert!(v.abs() > 1e-6, "{o:?}/{p:?} = {v} should be nonzero");
                    }
                }
            }
        }
    }

    /// Central differences against the analytic derivatives of the seed's closed forms
    /// at the sec. 3.3 defaults: dL2/dl = Sx/a, dH1/dh = r/(l+r), dL4/dd1 =
    /// sqrt2 t/(1-t), dH_a/dr = |d/c - b/a|, dd_l/dd1 = -t.
    #[test]
    fn central_differences_match_analytic_slopes() {
        let s = Structure::SEED_DEFAULT;
        let t = tab(&s);
        let (a, b, c, d) = abcd(&s);
        let tg = (s.gamma / 2.0).to_radians().tan();
        let cases = [
            (Output::L2, Param::L, s.sx / a),
            (Output::H1, Param::H, s.r / (s.l + s.r)),
            (Output::L4, Param::D1, 2f64.sqrt() * tg / (1.0 - tg)),
            (Output::HA, Param::R, (d / c - b / a).abs()),
            (Output::Dl, Param::D1, -tg),
        ];
        for (o, p, want) in cases {
            let got = t.get(o, p).unwrap();
            assert!((got - want).abs() < 1e-7, "{o:?}/{p:?}: {got} vs {want}");
        }
    }
}
