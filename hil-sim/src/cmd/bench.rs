//! `threadcam-sim bench`: the device's vision pipeline on a rendered frame, timed.
//!
//! The frame is rendered once into memory; each repetition then feeds its rows to a
//! fresh frame of the same `Pipeline` the firmware runs (ROI = whole frame, default
//! configuration), on one thread. Reported: median and best time per frame, Mpx/s,
//! and what was found (so a fast but broken pipeline cannot pass unnoticed).

use crate::render::{Scene, render};
use serde::Serialize;
use std::time::Instant;
use threadcam_firmware::vision::pipeline::Pipeline;
use threadcam_protocol::{Config, Roi, Vision};

/// Arguments of `threadcam-sim bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Repetitions (the median is reported).
    #[arg(long, default_value_t = 20)]
    pub repeat: u32,
    /// Frame width, px (default: the seed's 5480).
    #[arg(long, default_value_t = 5480)]
    pub width: u32,
    /// Frame height, px (default: the seed's 3648).
    #[arg(long, default_value_t = 3648)]
    pub height: u32,
    /// Blur sigma, px.
    #[arg(long, default_value_t = 1.0)]
    pub blur_px: f64,
    /// Noise sigma, grey levels.
    #[arg(long, default_value_t = 1.0)]
    pub noise: f64,
    /// Shot noise: variance per grey level of the expected level (grey levels^2 per
    /// grey level; 0.1: a sensor at 10 electrons per grey level).
    #[arg(long, default_value_t = 0.0)]
    pub shot: f64,
    /// Dust grains / iron filings on the crests and flanks.
    #[arg(long, default_value_t = 0)]
    pub dust: u32,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// View and helix of the rendered frame.
    #[command(flatten)]
    pub view: super::args::ViewArgs,
}

/// The measured figures.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    /// Frame width, px.
    pub width: u32,
    /// Frame height, px.
    pub height: u32,
    /// Repetitions.
    pub repeat: u32,
    /// Median time per frame, ms.
    pub median_ms: f64,
    /// Best time per frame, ms.
    pub best_ms: f64,
    /// Megapixels per second at the median.
    pub mpx_per_s: f64,
    /// Teeth found.
    pub teeth: usize,
    /// Flank lines found.
    pub lines: usize,
    /// Edge points labelled.
    pub edge_points: u32,
    /// Static RAM of the pipeline for this width class (5480 px), bytes.
    pub pipeline_bytes: usize,
    /// The rows (`push_row`: smoothing, pre-scan, candidates, labelling), best and
    /// median ms. Inside a row the stages interleave; their instructions are split by
    /// callgrind (BENCHMARKS.md, "Instructions on the desktop").
    pub rows_ms: [f64; 2],
    /// The end of frame (`finish`: teeth, lines, apex curves), best and median ms.
    pub finish_ms: [f64; 2],
    /// What the pipeline counted: candidates and why they were rejected, edge points,
    /// components.
    pub counters: threadcam_protocol::features::VisionCounters,
}

/// Runs the benchmark.
pub fn run_bench(args: &BenchArgs) -> anyhow::Result<()> {
    let mut scene = Scene::default();
    scene.camera.width = args.width;
    scene.camera.height = args.height;
    scene.camera.blur_px = args.blur_px;
    scene.camera.noise = args.noise;
    scene.camera.shot = args.shot;
    scene.contamination.dust = args.dust;
    args.view.apply(&mut scene);
    let (img, _truth) = render(&scene)?;
    let (w, h) = img.dimensions();
    let roi = Roi {
        x: 0,
        y: 0,
        width: u16::try_from(w)?,
        height: u16::try_from(h)?,
    };
    let rows: Vec<&[u8]> = img.as_raw().chunks(w as usize).collect();
    let config = Config::default();
    let mut pipeline: Box<Pipeline<5480>> = Box::new(Pipeline::new());
    let mut vision = Vision::default();
    let mut times = Vec::new();
    let mut rows_ms = Vec::new();
    let mut finish_ms = Vec::new();
    for _ in 0..args.repeat.max(1) {
        let t = Instant::now();
        pipeline
            .begin(&config, roi)
            .map_err(|e| anyhow::anyhow!("pipeline refused the frame: {e:?}"))?;
        for (y, row) in rows.iter().enumerate() {
            pipeline.push_row(y as u16, row);
        }
        let t_rows = t.elapsed();
        pipeline.finish(&mut vision);
        let t_all = t.elapsed();
        times.push(t_all.as_secs_f64() * 1e3);
        rows_ms.push(t_rows.as_secs_f64() * 1e3);
        finish_ms.push((t_all - t_rows).as_secs_f64() * 1e3);
    }
    let best_median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 2])
    };
    let (rows_best, rows_median) = best_median(&mut rows_ms);
    let (finish_best, finish_median) = best_median(&mut finish_ms);
    times.sort_by(f64::total_cmp);
    let median_ms = times[times.len() / 2];
    let report = BenchReport {
        width: w,
        height: h,
        repeat: args.repeat.max(1),
        median_ms,
        best_ms: times[0],
        mpx_per_s: f64::from(w) * f64::from(h) / 1e6 / (median_ms / 1e3),
        teeth: vision.teeth.len(),
        lines: vision.lines.len(),
        edge_points: vision.counters.edge_points,
        rows_ms: [rows_best, rows_median],
        finish_ms: [finish_best, finish_median],
        counters: vision.counters,
        pipeline_bytes: Pipeline::<5480>::RAM_BYTES,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} x {} px, {} runs: median {:.2} ms/frame (best {:.2}; rows {:.2} / {:.2}, end of frame {:.2} / {:.2}), {:.0} Mpx/s; {} teeth, {} lines, {} edge points; pipeline state {} B",
            report.width,
            report.height,
            report.repeat,
            report.median_ms,
            report.best_ms,
            report.rows_ms[1],
            report.rows_ms[0],
            report.finish_ms[1],
            report.finish_ms[0],
            report.mpx_per_s,
            report.teeth,
            report.lines,
            report.edge_points,
            report.pipeline_bytes
        );
    }
    Ok(())
}
