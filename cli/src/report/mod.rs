//! The CLI's renderings: the device's messages as text and JSON (this file), and what
//! the combining subcommands report alike ([`combined`]).

pub mod combined;
pub mod internal_thread;

use serde_json::{Value, json};
use threadcam_protocol::message::{Info, Stats};
use threadcam_protocol::{Config, Features, ThresholdMode};

/// `Info` as JSON, the board name as text.
pub fn info_json(info: &Info) -> Value {
    json!({
        "protocol_version": info.protocol_version,
        "firmware_version": info.firmware_version.to_string(),
        "board": info.board_name(),
        "sensor_width": info.sensor_width,
        "sensor_height": info.sensor_height,
        "capacities": info.capacities,
    })
}

/// `Info` as text lines.
pub fn info_text(info: &Info) -> String {
    let c = &info.capacities;
    format!(
        "board             {}\nfirmware          {}\nprotocol version  {}\nsensor            {} x {} px\nmax frame         {} x {} px\nmax link frame    {} B (row segments up to {} B)",
        info.board_name(),
        info.firmware_version,
        info.protocol_version,
        info.sensor_width,
        info.sensor_height,
        c.max_width,
        c.max_height,
        c.max_frame_len,
        c.max_row_segment
    )
}

fn mdeg(v: u32) -> String {
    format!("{:.3} deg", f64::from(v) / 1000.0)
}

fn q8(v: u16) -> String {
    format!("{:.3} px", f64::from(v) / 256.0)
}

/// A configuration as text lines.
pub fn config_text(c: &Config) -> String {
    let roi = c.roi.map_or("full frame".to_owned(), |r| {
        format!("x {} y {} w {} h {}", r.x, r.y, r.width, r.height)
    });
    let threshold = match c.threshold {
        ThresholdMode::Otsu => "otsu".to_owned(),
        ThresholdMode::Fixed { level } => format!("fixed {level}"),
        ThresholdMode::LocalMidpoint => "local midpoint".to_owned(),
    };
    let v = &c.vision;
    format!(
        "roi                   {roi}\nthreshold             {threshold}\naxis                  {:?}\nflank angle           {}\nDEDO Thred1 / Thred2  {} / {}\nedge threshold        {}\nmin component area    {} px\ninclination tolerance {}\nunion distance        {}\nmax tilt              {}\nflank end trim        {} points\nstrobe                {} us\nmode                  {:?}\nstripe threshold/peak {} / {}\nstripe width          {}..={} px",
        c.axis,
        mdeg(v.flank_angle_mdeg),
        q8(v.dedo_thred1_q8),
        q8(v.dedo_thred2_q8),
        v.edge_threshold,
        v.min_component_area,
        mdeg(v.inclination_tolerance_mdeg),
        q8(v.union_distance_q8),
        mdeg(v.max_tilt_mdeg),
        v.flank_end_trim,
        c.strobe_us,
        c.mode,
        c.stripe.threshold,
        c.stripe.min_peak,
        c.stripe.min_width,
        c.stripe.max_width
    )
}

fn px(p: &threadcam_protocol::Point) -> String {
    format!(
        "({:.2}, {:.2})",
        f64::from(p.x_q8) / 256.0,
        f64::from(p.y_q8) / 256.0
    )
}

/// The vision features as text lines: axis, lines, teeth (at most `max_teeth`
/// listed) and the stage counters that explain rejections.
pub fn vision_text(v: &threadcam_protocol::Vision, max_teeth: usize) -> String {
    let c = &v.counters;
    let mut out = format!(
        "axis {}, levels dark {} bright {}; {} flank lines, {} teeth",
        v.axis.map_or("not found".to_owned(), |a| format!("{a:?}")),
        v.dark,
        v.bright,
        v.lines.len(),
        v.teeth.len()
    );
    for (i, t) in v.teeth.iter().take(max_teeth).enumerate() {
        out.push_str(&format!(
            "\n  tooth {i:2} {:?}: apex {} crest {} root {}",
            t.side,
            px(&t.apex),
            t.crest.as_ref().map_or("-".to_owned(), px),
            t.root.as_ref().map_or("-".to_owned(), px)
        ));
    }
    if v.teeth.len() > max_teeth {
        out.push_str(&format!("\n  ... {} more", v.teeth.len() - max_teeth));
    }
    out.push_str(&format!(
        "\nedge points {} (rejected: contrast {}, direction {}, DEDO {}, width {}); components {} (filtered: area {}, inclination {}); united {}, outlier fragments {}; teeth rejected: partial {}, short flank {}, irregular {}, unmatched flanks {}{}",
        c.edge_points,
        c.rejected_contrast,
        c.rejected_direction,
        c.rejected_dedo,
        c.rejected_width,
        c.components_closed,
        c.filtered_area,
        c.filtered_inclination,
        c.united,
        c.rejected_fragments,
        c.partial_teeth,
        c.short_flanks,
        c.irregular_teeth,
        c.unmatched_flanks,
        if c.overflowed() { "; CAPACITY OVERFLOW" } else { "" }
    ));
    out
}

/// Features as text lines.
pub fn features_text(f: &Features) -> String {
    let s = &f.stats;
    let vision = match f.mode {
        threadcam_protocol::Mode::Silhouette => vision_text(&f.vision, 6),
        threadcam_protocol::Mode::Stripe => stripe_text(&f.stripe),
    };
    format!(
        "frame {} ({:?}), {} x {} px, roi x {} y {} w {} h {}\ngrey min {} max {} mean {:.2}, Otsu threshold {}, threshold used {}\npixels {}\n{vision}",
        f.frame_id,
        f.source,
        f.width,
        f.height,
        f.roi.x,
        f.roi.y,
        f.roi.width,
        f.roi.height,
        s.min,
        s.max,
        f64::from(s.mean_q8) / 256.0,
        s.otsu_threshold,
        f.threshold,
        s.pixels
    )
}

/// The stripe summary of a stripe-mode frame as one text line.
pub fn stripe_text(s: &threadcam_protocol::StripeSummary) -> String {
    format!(
        "stripe: {} points from {} runs (rejected: dim {}, narrow {}, wide {}, ROI border {}; dropped {})",
        s.points,
        s.runs,
        s.rejected_dim,
        s.rejected_narrow,
        s.rejected_wide,
        s.rejected_border,
        s.dropped
    )
}

/// Stats as text lines.
pub fn stats_text(s: &Stats) -> String {
    let l = &s.link;
    format!(
        "frames processed  {} (sensor {}, injected {}, abandoned injections {})\nrequests          {} (repeats answered from store {}, errors {}, configs rejected {})\nsensor faults     {}\nlink frames ok    {}\nlink errors       crc {}, too long {}, cobs {}, too short {}, malformed {}, unknown variant {}",
        s.frames_processed,
        s.frames_from_sensor,
        s.frames_injected,
        s.injections_abandoned,
        s.requests,
        s.repeats,
        s.errors,
        s.configs_rejected,
        s.sensor_faults,
        l.frames_ok,
        l.crc,
        l.too_long,
        l.cobs,
        l.too_short,
        l.malformed,
        l.unknown_variant
    )
}
