//! Human-readable and JSON renderings of what the device says.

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
        "roi                   {roi}\nthreshold             {threshold}\naxis                  {:?}\nflank angle           {}\nDEDO Thred1 / Thred2  {} / {}\nedge threshold        {}\nmin component area    {} px\ninclination tolerance {}\nunion distance        {}\nmax tilt              {}\nstrobe                {} us",
        c.axis,
        mdeg(v.flank_angle_mdeg),
        q8(v.dedo_thred1_q8),
        q8(v.dedo_thred2_q8),
        v.edge_threshold,
        v.min_component_area,
        mdeg(v.inclination_tolerance_mdeg),
        q8(v.union_distance_q8),
        mdeg(v.max_tilt_mdeg),
        c.strobe_us
    )
}

/// Features as text lines.
pub fn features_text(f: &Features) -> String {
    let s = &f.stats;
    format!(
        "frame {} ({:?}), {} x {} px, roi x {} y {} w {} h {}\ngrey min {} max {} mean {:.2}, Otsu threshold {}, threshold used {}\npixels {}",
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
