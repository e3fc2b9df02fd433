//! `threadcam measure-internal`'s output: one frame's JSON object and text lines,
//! and those of the frames combined (`--combine`; keys: README
//! "threadcam measure-internal").

use std::path::{Path, PathBuf};
use threadcam_host::tolerance::Verdict;
use threadcam_internal::{Combined, InternalMeasurement, InternalRun, Parameters};

/// The JSON object of one measured frame (keys: README "threadcam measure-internal").
pub fn json(
    name: &str,
    run: &InternalRun,
    verdict: &Verdict,
    overlay: Option<&Path>,
) -> serde_json::Value {
    let m = &run.measurement;
    let sides: Vec<serde_json::Value> = m
        .sides
        .iter()
        .map(|s| {
            serde_json::json!({
                "side": s.face.side(),
                "mirror": s.face.name(),
                "points": s.profile.len(),
                "outliers": s.outliers,
                "crests": s.crests.len(),
                "roots": s.roots.len(),
                "tooth_height_mm": s.lines.tooth_height_mm,
                "tooth_height_se_mm": s.lines.tooth_height_se_mm,
                "slope": s.lines.slope,
                "slope_se": s.lines.slope_se,
                "crest_line_mm": [s.lines.crest_intercept_mm, s.lines.slope],
                "root_line_mm": [s.lines.root_intercept_mm, s.lines.slope],
                "line_rms_um": s.apex_lines.rms_mm * 1e3,
                "apexes": s.crests.iter().chain(&s.roots).collect::<Vec<_>>(),
                "apex_lines": s.apex_lines,
                "form": s.form.as_ref().map(|f| serde_json::json!({
                    "fit": f,
                    "included_angle_deg": f.form.included_angle_deg(),
                    "root_trunc_mm": f.form.root_trunc_mm(),
                })),
            })
        })
        .collect();
    let ex = run.extraction.as_ref();
    let mut o = serde_json::json!({
        "image": name,
        "pitch_mm": m.pitch_mm,
        "taper_mm_per_m": m.taper_mm_per_m,
        "tooth_height_mm": m.tooth_height_mm,
        "uncertainty": {
            "k": 1,
            "kind": "standard errors of the fits: tooth height and taper from the form fits over every point, inflated for neighbouring points' correlated errors (the apex lines' own, uninflated, where a side's form fit failed: sides[].form null); pitch and lead from the scatter of the apex and flank-crossing positions, one per feature; the tooth height's combined with the blur bias the correction leaves, when the rig has a PSF (uncertainty.budget); calibration, other repeating extractor bias and form deviations not included",
            "pitch_mm": m.pitch_se_mm,
            "taper_mm_per_m": m.taper_se_mm_per_m,
            "tooth_height_mm": m.parameters().tooth_height_u_mm(),
            "lead_mm": m.lead_se_mm,
            "budget": budget_json(&m.parameters(), Some(run)),
        },
        "verdict": verdict,
        "lead": {
            "threads": m.lead_threads,
            "mm": m.lead_mm,
            "in_view": m.lead_in_view,
        },
        "pitch_rms_um": m.pitch_rms_mm * 1e3,
        "axis_offset": {
            "mm": m.axis_offset_mm,
            "se_mm": m.axis_offset_se_mm,
            "note": "how far the laser plane passed from the thread's axis, from the two sides' phase; the profiles were mapped to the axial section with it",
        },
        "pitch_diameter_mm": m.pitch_diameter_mm,
        "pitch_diameter_at_u_mm": m.pitch_diameter_at_u_mm,
        "axis": m.axis,
        "sides": sides,
        "points": {
            "extracted": run.points_px.len(),
            "reconstructed": run.real.len(),
            "outside_prism": run.dropped.outside_prism,
            "beside_ridge": run.dropped.beside_ridge,
        },
        "extractor": {
            "name": if ex.is_some() { "steger" } else { "device" },
            "sigma_px": ex.map(|e| e.sigma_px),
            "threshold": ex.map(|e| e.threshold),
            "centre_mode": ex.map(|e| e.mode),
            // The ghost taken off the frame (rig-ghost; null when none stood out).
            "ghost": run.ghost,
            // The ghost taken off the device's centroids (the rig's model; null
            // without one).
            "ghost_correction": run.ghost_correction,
        },
        // The lens PSF the centres were corrected for (the rig's psf_sigma_px; null:
        // no correction: a rig file without it, or the device's centroids).
        "blur": {
            "psf_sigma_px": run.blur_correction.and(run.psf_sigma_px),
            "rig_psf_sigma_px": run.psf_sigma_px,
            "sheet_mm": run.blur_correction.and(run.sheet_mm),
            "correction": run.blur_correction,
        },
        "elapsed_ms": run.elapsed_ms,
    });
    if let (Some(p), Some(obj)) = (overlay, o.as_object_mut()) {
        obj.insert("overlay".into(), serde_json::json!(p.display().to_string()));
    }
    o
}

/// The text lines of one measured frame.
pub fn text(name: &str, run: &InternalRun, v: &Verdict) -> String {
    let m = &run.measurement;
    let st = |key: &str| {
        v.parameters
            .iter()
            .find(|p| p.parameter == key)
            .map_or("", |p| p.status.name())
    };
    let mut t = format!(
        "{name}: {} stripe points ({} reconstructed)\n  pitch         {:.4} mm ± {:.4} (k=1)  {}\n  lead/{:<2}       {:.4} mm ± {:.4}{}  {}\n  tooth height  {:.4} mm ± {:.4}  {}\n  taper         {:.3} mm/m ± {:.3}, {}  {}",
        run.points_px.len(),
        run.real.len(),
        m.pitch_mm,
        m.pitch_se_mm,
        st("pitch_mm"),
        m.lead_threads,
        m.lead_mm,
        m.lead_se_mm,
        if m.lead_in_view {
            ""
        } else {
            " (extrapolated)"
        },
        st("lead_deviation_mm"),
        m.tooth_height_mm,
        m.parameters().tooth_height_u_mm(),
        st("tooth_height_mm"),
        m.taper_mm_per_m,
        m.taper_se_mm_per_m,
        m.taper_direction.name(),
        st("taper_mm_per_m"),
    );
    for s in &m.sides {
        t.push_str(&format!(
            "\n  {:<5} ({}): {} crests, {} roots, tooth height {:.4} mm, apex line rms {:.1} um",
            s.face.side(),
            s.face.name(),
            s.crests.len(),
            s.roots.len(),
            s.lines.tooth_height_mm,
            s.apex_lines.rms_mm * 1e3
        ));
        match &s.form {
            Some(f) => t.push_str(&format!(
                "; form fit: {} points, rms {:.1} um, flank angle {:.2} deg",
                f.points,
                f.rms_mm * 1e3,
                f.form.included_angle_deg()
            )),
            None => t.push_str("; form fit failed: apex lines used"),
        }
    }
    if let Some(g) = &run.ghost {
        t.push_str(&format!(
            "\n  ghost taken off the frame: offset {:+.3} mm, peak {:.1} grey levels, sigma {:.2} px",
            g.offset_mm, g.peak, g.sigma_px
        ));
    }
    if let Some(c) = &run.ghost_correction {
        t.push_str(&format!(
            "\n  ghost taken off the centroids (the rig's model, offset {:+.3} mm): {} points moved, by {:.3} px on average, {:.3} px at most",
            c.model.offset_mm, c.corrected, c.mean_shift_px, c.max_shift_px
        ));
    }
    t.push_str(&format!(
        "\n  verdict ({}): {}",
        v.standard,
        v.overall.name()
    ));
    t
}

/// The combined frames' JSON object (`--combine`): `measured` the frames measured
/// (name, measurement, overlay written), `failed` those without a thread (name, why).
pub fn combined_json(
    c: &Combined,
    verdict: &Verdict,
    measured: &[(String, InternalMeasurement, Option<PathBuf>)],
    failed: &[(String, String)],
) -> serde_json::Value {
    let p = &c.parameters;
    let name_of = |i: usize| measured[i].0.as_str();
    let frames: Vec<serde_json::Value> = measured
        .iter()
        .enumerate()
        .map(|(i, (name, m, overlay))| {
            serde_json::json!({
                "image": name,
                "overlay": overlay.as_ref().map(|p| p.display().to_string()),
                "used": c.used.contains(&i),
                "pitch_mm": m.pitch_mm,
                "taper_mm_per_m": m.taper_mm_per_m,
                "taper_direction": m.taper_direction.name(),
                "tooth_height_mm": m.tooth_height_mm,
                "lead_mm": m.lead_mm,
                "uncertainty": {
                    "k": 1,
                    "pitch_mm": m.pitch_se_mm,
                    "taper_mm_per_m": m.taper_se_mm_per_m,
                    "tooth_height_mm": m.parameters().tooth_height_u_mm(),
                    "lead_mm": m.lead_se_mm,
                    "budget": budget_json(&m.parameters(), None),
                },
            })
        })
        .collect();
    let (rejected, failed_json) =
        super::combined::rejected_and_failed_json(&c.rejected, name_of, failed);
    serde_json::json!({
        "combined": true,
        "pitch_mm": p.pitch_mm,
        "taper_mm_per_m": p.taper_mm_per_m,
        "tooth_height_mm": p.tooth_height_mm,
        "uncertainty": {
            "k": 1,
            "kind": "Type A: standard error of the mean from the scatter of the frames used (sd / sqrt(n)), never below what the frames' own fits predict for the mean (uncertainty.predicted_from_fits); covers what varies between rotations (speckle, noise, the thread around its circumference); the tooth height's adds the blur bias the correction leaves (the frames' mean blur term: it repeats on every frame and does not average down; uncertainty.budget); calibration and other extractor bias that repeats not included; one frame's fit standard error instead where the frames are not independent views (frames.independent false)",
            "pitch_mm": p.pitch_se_mm,
            "taper_mm_per_m": p.taper_se_mm_per_m,
            "tooth_height_mm": p.tooth_height_u_mm(),
            "lead_mm": p.lead_se_mm,
            "predicted_from_fits": c.predicted_se,
            "budget": budget_json(p, None),
        },
        "verdict": verdict,
        "lead": {"threads": p.lead_threads, "mm": p.lead_mm},
        "frame_sd": c.frame_sd,
        "frames": {
            "given": measured.len() + failed.len(),
            "measured": measured.len(),
            "used": c.used.len(),
            "independent": c.independent,
            "rejected": rejected,
            "failed": failed_json,
            "each": frames,
        },
    })
}

/// The combined frames' text lines (`--combine`; arguments as [`combined_json`]).
pub fn combined_text(
    c: &Combined,
    verdict: &Verdict,
    measured: &[(String, InternalMeasurement, Option<PathBuf>)],
    failed: &[(String, String)],
) -> String {
    let p = &c.parameters;
    let name_of = |i: usize| measured[i].0.as_str();
    let st = |key: &str| {
        verdict
            .parameters
            .iter()
            .find(|v| v.parameter == key)
            .map_or("", |v| v.status.name())
    };
    let mut t = format!(
        "combined over {} frames ({} measured, {} used)",
        measured.len() + failed.len(),
        measured.len(),
        c.used.len()
    );
    t.push_str(&super::combined::rejected_text(&c.rejected, name_of));
    t.push_str(&format!(
        "\n  pitch         {:.5} mm ± {:.2} um (k=1, {})  {}\n  lead/{:<2}       {:.4} mm ± {:.4}  {}\n  tooth height  {:.4} mm ± {:.4}  {}\n  taper         {:.3} mm/m ± {:.3}, {}  {}\n  one frame's sd: pitch {:.2} um, tooth height {:.2} um, taper {:.3} mm/m\n  verdict ({}): {}",
        p.pitch_mm,
        p.pitch_se_mm * 1e3,
        if c.independent {
            "the frames' scatter"
        } else {
            "one frame's: the frames are not independent views"
        },
        st("pitch_mm"),
        p.lead_threads,
        p.lead_mm,
        p.lead_se_mm,
        st("lead_deviation_mm"),
        p.tooth_height_mm,
        p.tooth_height_u_mm(),
        st("tooth_height_mm"),
        p.taper_mm_per_m,
        p.taper_se_mm_per_m,
        p.taper_direction.name(),
        st("taper_mm_per_m"),
        c.frame_sd.pitch_mm * 1e3,
        c.frame_sd.tooth_height_mm * 1e3,
        c.frame_sd.taper_mm_per_m,
        verdict.standard,
        verdict.overall.name()
    ));
    t
}

/// The tooth height's uncertainty budget (k = 1, mm): the fit's standard error and the
/// blur term, with how the blur term was evaluated when `run` tells (one frame).
fn budget_json(p: &Parameters, run: Option<&InternalRun>) -> serde_json::Value {
    let mut th = serde_json::json!({
        "fit_se": p.tooth_height_se_mm,
        "blur": p.tooth_height_blur_u_mm,
    });
    if let (Some(run), Some(obj)) = (run, th.as_object_mut()) {
        let blur = match (&run.blur_budget, run.psf_sigma_px) {
            (Some(b), _) => serde_json::json!({
                "basis": b.basis,
                "method": b.basis.describe(),
                "uncorrected_tooth_height_mm": b.uncorrected_tooth_height_mm,
                "applied_tooth_height_mm": b.applied_tooth_height_mm,
                "other_tooth_height_mm": b.other_tooth_height_mm,
            }),
            (None, None) => serde_json::json!({
                "basis": null,
                "method": "not included: the rig has no psf_sigma_px (calibrate-internal step b)",
            }),
            (None, Some(_)) => serde_json::json!({
                "basis": null,
                "method": "not evaluated: the uncorrected centres gave no tooth height",
            }),
        };
        obj.insert("blur_term".into(), blur);
    }
    serde_json::json!({ "tooth_height_mm": th })
}
