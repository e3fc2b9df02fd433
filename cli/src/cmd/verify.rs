//! `threadcam verify`: per-block statistics and the MPEE statement from gauge-block
//! measurements (issue 5 item 6; seed 000 Table 3). Rules: `gauge::verify`.

use super::print_json;
use crate::BadInput;
use std::path::PathBuf;
use threadcam_host::gauge::verify::{Kind, MpeeBasis, block_stats, mpee, parse_csv};

/// Arguments of `threadcam verify`.
#[derive(clap::Args)]
pub struct Args {
    /// CSV of rows kind,nominal,measured[,position] (kind: length in mm, angle in
    /// degrees, pin (a gauge pin's diameter, mm: counted as a length) or plug (a
    /// thread plug gauge's pitch diameter, mm); a header line is allowed); `-` reads
    /// stdin.
    // The help text's brackets are the syntax, not links.
    #[allow(rustdoc::broken_intra_doc_links)]
    #[arg(value_name = "CSV")]
    csv: PathBuf,
    /// What the MPEE statement bounds: mean (each block's mean deviation, as the seed)
    /// or max (the largest single deviation).
    #[arg(long, default_value = "mean")]
    basis: MpeeBasis,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `threadcam verify`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let text = if args.csv.as_os_str() == "-" {
        std::io::read_to_string(std::io::stdin()).map_err(|e| BadInput(format!("stdin: {e}")))?
    } else {
        std::fs::read_to_string(&args.csv)
            .map_err(|e| BadInput(format!("{}: {e}", args.csv.display())))?
    };
    let rows = parse_csv(&text).map_err(|e| BadInput(format!("{}: {e}", args.csv.display())))?;
    let blocks = block_stats(&rows);
    let m = mpee(&blocks, args.basis);
    if args.json {
        return print_json(&serde_json::json!({"blocks": blocks, "mpee": m}));
    }
    out!(
        "{:<7} {:>9} {:>3} {:>11} {:>10} {:>10} {:>12}",
        "kind",
        "nominal",
        "n",
        "mean",
        "sigma",
        "u_A",
        "max dev"
    );
    for b in &blocks {
        let (unit, f, du) = match b.kind {
            Kind::Length => ("mm", 1000.0, "um"),
            Kind::Angle => ("deg", 3600.0, "''"),
        };
        out!(
            "{:<7} {:>6} {unit} {:>3} {:>11.4} {:>10} {:>10} {:>9.1} {du}",
            b.gauge.csv_kind(b.kind),
            b.nominal,
            b.n,
            b.mean,
            // Undefined for one measurement.
            b.sigma.map_or("-".into(), |s| format!("{s:.4}")),
            b.u_a.map_or("-".into(), |s| format!("{s:.4}")),
            b.max_deviation * f
        );
    }
    if let Some(s) = &m.length {
        out!(
            "MPEE (length: blocks and pins, basis {:?}): {s}, L in mm",
            m.basis
        );
    }
    if let Some(s) = &m.angle {
        out!("MPEE (angle, basis {:?}): {s}", m.basis);
    }
    if let Some(s) = &m.plug {
        out!("MPEE (plug pitch diameter, basis {:?}): {s}", m.basis);
    }
    Ok(())
}
