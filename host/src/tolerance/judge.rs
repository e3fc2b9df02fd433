//! The verdict on one measured external thread: its parameters (with their expanded
//! uncertainties) against a tolerance (`threadcam measure`, `threadcam demo`).

use super::{Measured, Param, Tolerance, Verdict, verdict};
use crate::measure::{Measurement, batch};

/// The verdict on a measurement.
pub fn judge(tol: &Tolerance, m: &Measurement) -> Verdict {
    verdict(tol, |p: Param| {
        batch::value(m, p).map(|e| Measured {
            value: e.value,
            uncertainty: e.uncertainty,
        })
    })
}
