//! A measurement as JSON (the keys issue 4 fixes, plus more) and as a text table.
//!
//! JSON keys per image: `image`, `width`, `height`, `axis`, `mapping`, `pitch_mm`,
//! `pitch_upper_mm`, `pitch_lower_mm`, `major_diameter_mm`, `minor_diameter_mm`,
//! `pitch_diameter_mm` (standard sense), `effective_diameter_mm` ((major+minor)/2),
//! `flank_angle_deg`, `half_angles_deg` ([left, right]), `teeth`, `teeth_upper`,
//! `teeth_lower`, `elapsed_ms`, `uncertainty` (k = 2, per parameter, same keys and
//! units), `rejected` (teeth rejected as outliers, per parameter), `per_tooth`,
//! `counters` (the device pipeline's stage counters), `model` (`projection`,
//! `assumed`, `camera_distance_mm`, `hand`, `starts`, `object`, `applied` (false: the
//! helix model could not be built, the values are the outline's): how the outline was
//! read), `lost` (for each parameter that is `null`, which stage lost it and why) and
//! `outline_correction` (per parameter, what the helix model changed:
//! `pitch_um`, `major_diameter_um`, `minor_diameter_um`, `pitch_diameter_um`,
//! `effective_diameter_um`, `flank_angle_deg`, `half_angle_left_deg`,
//! `half_angle_right_deg`; `null` with `--planar`), and from `threadcam measure`
//! `verdict` (with a tolerance) and `overlay` (its path). A value that could not be
//! measured is `null`. `elapsed_ms`: the pipeline and the parameters, without image
//! decoding; with `--port`, from the request to the parameters (the frame's transfer
//! and the device's processing included).

use super::{Mapping, Measurement, robust::Estimate};
use serde_json::{Map, Value, json};
use threadcam_protocol::Axis;

const KEYS: [&str; 8] = [
    "pitch_mm",
    "pitch_upper_mm",
    "pitch_lower_mm",
    "major_diameter_mm",
    "minor_diameter_mm",
    "pitch_diameter_mm",
    "effective_diameter_mm",
    "flank_angle_deg",
];

fn estimates(m: &Measurement) -> [Option<Estimate>; 8] {
    let p = &m.params;
    [
        p.pitch,
        p.pitch_upper,
        p.pitch_lower,
        p.major_diameter,
        p.minor_diameter,
        p.pitch_diameter,
        p.effective_diameter,
        p.flank_angle,
    ]
}

/// Why each parameter that was not measured is missing (JSON `lost`: key -> reason;
/// empty when every parameter was measured), from what the device reported per tooth.
pub fn lost(m: &Measurement) -> Map<String, Value> {
    let p = &m.params;
    let mut out = Map::new();
    let side = |s: &str| p.teeth.iter().filter(|t| t.side == s).count();
    let with = |s: &str, f: fn(&super::ToothParams) -> bool| {
        p.teeth.iter().filter(|t| t.side == s && f(t)).count()
    };
    let (nu, nl) = (side("upper"), side("lower"));
    let profiles = |what: &str, f: fn(&super::ToothParams) -> bool| {
        let (cu, cl) = (with("upper", f), with("lower", f));
        format!(
            "needs {what} on both profiles: the device reported {what} on {cu} of {nu} upper and {cl} of {nl} lower teeth (a {what} needs at least {} flat-class edge points between the flanks: too narrow or too rounded at this scale, or covered by dirt)",
            threadcam_firmware::vision::teeth::MIN_NARROW_FLAT_POINTS
        )
    };
    if p.pitch.is_none() {
        out.insert(
            "pitch_mm".into(),
            json!(format!(
                "needs two teeth on a profile: {nu} upper, {nl} lower teeth measured"
            )),
        );
    }
    if p.major_diameter.is_none() {
        out.insert(
            "major_diameter_mm".into(),
            json!(profiles("crest points", |t| t.crest_mm.is_some())),
        );
    }
    if p.minor_diameter.is_none() {
        out.insert(
            "minor_diameter_mm".into(),
            json!(profiles("root points", |t| t.root_mm.is_some())),
        );
    }
    if p.pitch_diameter.is_none() {
        out.insert(
            "pitch_diameter_mm".into(),
            json!(if p.pitch.is_none() {
                "needs the pitch".to_string()
            } else {
                format!("needs teeth on both profiles: {nu} upper, {nl} lower")
            }),
        );
    }
    if p.effective_diameter.is_none() {
        out.insert(
            "effective_diameter_mm".into(),
            json!("needs the major and the minor diameter"),
        );
    }
    if p.flank_angle.is_none() {
        out.insert("flank_angle_deg".into(), json!("no tooth measured"));
    }
    out
}

fn axis_name(a: Option<Axis>) -> &'static str {
    match a {
        Some(Axis::Horizontal) => "horizontal",
        Some(Axis::Vertical) => "vertical",
        None => "none",
    }
}

/// The mapping as JSON: `{"mm_per_px": S}` or `{"calibration": FILE}`.
pub fn mapping_json(map: &Mapping, calibration: Option<&str>) -> Value {
    match map {
        Mapping::Scale(s) => json!({ "mm_per_px": s }),
        Mapping::Calibrated(_) => json!({ "calibration": calibration }),
    }
}

/// One image's JSON object.
pub fn json(image: &str, mapping: Value, m: &Measurement) -> Value {
    let p = &m.params;
    let mut o = Map::new();
    o.insert("image".into(), json!(image));
    o.insert("width".into(), json!(m.width));
    o.insert("height".into(), json!(m.height));
    o.insert("axis".into(), json!(axis_name(m.vision.axis)));
    o.insert("mapping".into(), mapping);
    let est = estimates(m);
    let (mut unc, mut rej) = (Map::new(), Map::new());
    for (k, e) in KEYS.iter().zip(est) {
        o.insert((*k).into(), json!(e.map(|e| e.value)));
        unc.insert((*k).into(), json!(e.and_then(|e| e.uncertainty)));
        rej.insert((*k).into(), json!(e.map(|e| e.rejected)));
    }
    let halves = [p.half_angle_left, p.half_angle_right];
    o.insert(
        "half_angles_deg".into(),
        json!(halves.map(|e| e.map(|e| e.value))),
    );
    unc.insert(
        "half_angles_deg".into(),
        json!(halves.map(|e| e.and_then(|e| e.uncertainty))),
    );
    rej.insert(
        "half_angles_deg".into(),
        json!(halves.map(|e| e.map(|e| e.rejected))),
    );
    o.insert("teeth".into(), json!(p.teeth.len()));
    let count = |s: &str| p.teeth.iter().filter(|t| t.side == s).count();
    o.insert("teeth_upper".into(), json!(count("upper")));
    o.insert("teeth_lower".into(), json!(count("lower")));
    o.insert("unmappable_teeth".into(), json!(p.unmappable_teeth));
    o.insert("elapsed_ms".into(), json!(m.elapsed_ms));
    o.insert("uncertainty".into(), Value::Object(unc));
    o.insert("rejected".into(), Value::Object(rej));
    o.insert("axis_direction".into(), json!(p.axis_direction));
    o.insert("per_tooth".into(), json!(p.teeth));
    o.insert("counters".into(), json!(m.vision.counters));
    o.insert("lost".into(), Value::Object(lost(m)));
    o.insert("model".into(), json!(m.model));
    o.insert("outline_correction".into(), json!(m.outline_correction));
    Value::Object(o)
}

fn fmt(e: Option<Estimate>, unit: &str, digits: usize, scale: f64, u_unit: &str) -> String {
    match e {
        None => "-".into(),
        Some(e) => {
            let u = e
                .uncertainty
                .map_or("-".into(), |u| format!("{:.2} {u_unit}", u * scale));
            format!(
                "{:.*} {unit}  ± {u} (k=2)  n {} rejected {}",
                digits, e.value, e.n, e.rejected
            )
        }
    }
}

/// One image as text lines.
pub fn text(image: &str, m: &Measurement) -> String {
    let p = &m.params;
    let mm = |e| fmt(e, "mm", 4, 1e3, "um");
    let deg = |e| fmt(e, "deg", 3, 1.0, "deg");
    let rows = [
        ("pitch", mm(p.pitch)),
        ("  upper profile", mm(p.pitch_upper)),
        ("  lower profile", mm(p.pitch_lower)),
        ("major diameter", mm(p.major_diameter)),
        ("minor diameter", mm(p.minor_diameter)),
        ("pitch diameter", mm(p.pitch_diameter)),
        ("(major+minor)/2", mm(p.effective_diameter)),
        ("flank angle", deg(p.flank_angle)),
        ("half angle left", deg(p.half_angle_left)),
        ("half angle right", deg(p.half_angle_right)),
    ];
    let mut s = format!(
        "{image}: {} x {} px, axis {}, {} teeth, {:.1} ms",
        m.width,
        m.height,
        axis_name(m.vision.axis),
        p.teeth.len(),
        m.elapsed_ms
    );
    for (k, v) in rows {
        s.push_str(&format!("\n  {k:<17} {v}"));
    }
    s.push_str(&format!("\n  {:<17} {}", "model", model_text(m)));
    for (k, why) in lost(m) {
        s.push_str(&format!(
            "\n  not measured: {k}: {}",
            why.as_str().unwrap_or_default()
        ));
    }
    s
}

/// The model line: projection (assumed or calibrated), hand, starts, and what the
/// helix model changed in the pitch diameter and the included angle.
pub fn model_text(m: &Measurement) -> String {
    let md = &m.model;
    let proj = format!(
        "{}{}",
        md.projection,
        if md.assumed { " (assumed)" } else { "" }
    );
    let dist = md
        .camera_distance_mm
        .map_or(String::new(), |d| format!(" at {d:.1} mm"));
    let not_applied = if md.applied {
        ""
    } else {
        ", HELIX MODEL NOT APPLIED (no axis or pitch to build it on): the outline's values, uncorrected"
    };
    let corr = match &m.outline_correction {
        Some(c) => format!(
            ", outline correction: pitch diameter {} um, angle {} deg{}",
            c.pitch_diameter_um
                .map_or("-".into(), |v| format!("{v:+.2}")),
            c.flank_angle_deg.map_or("-".into(), |v| format!("{v:+.4}")),
            match c.teeth_uncorrected {
                0 => String::new(),
                1 => ", 1 tooth left out (the model could not be built for it)".into(),
                n => format!(", {n} teeth left out (the model could not be built for them)"),
            }
        ),
        None => String::new(),
    };
    format!(
        "{proj}{dist}, {}, {}-hand, {} start{}{corr}{not_applied}",
        md.object,
        md.hand,
        md.starts,
        if md.starts == 1 { "" } else { "s" }
    )
}

/// A verdict as text lines: the overall decision, then one line per toleranced
/// parameter with its limits.
pub fn verdict_text(v: &crate::tolerance::Verdict) -> String {
    let lim = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.4}"));
    let mut s = format!(
        "  verdict ({}): {}",
        v.standard,
        v.overall.name().to_uppercase()
    );
    for p in &v.parameters {
        let value = p.value.map_or("not measured".into(), |x| format!("{x:.4}"));
        let u = p
            .uncertainty
            .map_or(String::new(), |u| format!(" ± {u:.5}"));
        s.push_str(&format!(
            "\n    {:<22} {:<13} {value}{u} in [{}, {}]{}",
            p.parameter,
            p.status.name(),
            lim(p.min),
            lim(p.max),
            p.reason
                .as_deref()
                .map_or(String::new(), |r| format!(" ({r})"))
        ));
    }
    s
}
