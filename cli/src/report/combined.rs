//! What `measure-internal --combine` and `measure-step --combine` report alike: the
//! frames left out (no thread, no two steps) and the frames rejected as outliers.

use serde_json::Value;
use threadcam_internal::revolution::Rejected;

/// Why a frame was left out, without the `"{name}: "` its error starts with.
pub fn left_out_reason(name: &str, e: &anyhow::Error) -> String {
    let why = format!("{e:#}");
    why.strip_prefix(&format!("{name}: "))
        .unwrap_or(&why)
        .to_string()
}

/// The frames left out `(name, why)`, on stderr.
pub fn say_left_out(failed: &[(String, String)]) {
    for (name, e) in failed {
        eprintln!("threadcam: {name}: left out of the combination: {e}");
    }
}

/// JSON `frames.rejected` and `frames.failed`; `name_of` names a frame by its index.
pub fn rejected_and_failed_json<'a>(
    rejected: &[Rejected],
    name_of: impl Fn(usize) -> &'a str,
    failed: &[(String, String)],
) -> (Value, Value) {
    let rejected = rejected
        .iter()
        .map(|r| {
            serde_json::json!({
                "image": name_of(r.frame),
                "parameter": r.parameter,
                "robust_sigmas": r.sigmas,
            })
        })
        .collect();
    let failed = failed
        .iter()
        .map(|(n, e)| serde_json::json!({"image": n, "error": e}))
        .collect();
    (Value::Array(rejected), Value::Array(failed))
}

/// One text line a rejected frame.
pub fn rejected_text<'a>(rejected: &[Rejected], name_of: impl Fn(usize) -> &'a str) -> String {
    rejected
        .iter()
        .map(|r| {
            format!(
                "\n  rejected: {} ({} {:.1} robust sigmas from the median)",
                name_of(r.frame),
                r.parameter,
                r.sigmas
            )
        })
        .collect()
}
