//! `threadcam config get|set`: read or change the device configuration.
//!
//! `set` reads the configuration in force, changes only the fields given, checks the
//! result against the device's sensor with the same validation the device runs, and
//! sends it whole: the device applies all of it or none. If the request fails (a
//! refusal, a lost answer), the configuration is read back: when the device holds
//! what was asked the change succeeded; otherwise what it holds is printed (as
//! `get` prints it) and the command fails (exit 3, or 2 for a refused value).

use super::{PortArgs, print_json};
use crate::BadInput;
use crate::report::config_text;
use threadcam_protocol::{AxisMode, Config, Mode, Roi, ThresholdMode};

/// Arguments of `threadcam config`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Action,
}

#[derive(clap::Subcommand)]
enum Action {
    /// Print the configuration in force.
    Get {
        #[command(flatten)]
        port: PortArgs,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Change some fields and apply the whole configuration atomically.
    Set(SetArgs),
}

/// Fields `config set` can change; absent ones keep their value.
#[derive(clap::Args)]
struct SetArgs {
    #[command(flatten)]
    port: PortArgs,
    /// Region of interest X,Y,WIDTH,HEIGHT in pixels, or "full".
    #[arg(long, value_parser = parse_roi)]
    roi: Option<RoiArg>,
    /// Threshold: otsu, local, or fixed:LEVEL (1..=254).
    #[arg(long, value_parser = parse_threshold)]
    threshold: Option<ThresholdMode>,
    /// Thread axis direction.
    #[arg(long, value_enum)]
    axis: Option<AxisArg>,
    /// Nominal included flank angle, degrees (20..=120).
    #[arg(long, value_name = "DEG")]
    flank_angle: Option<f64>,
    /// DEDO Thred1 (seed Eq. 8), pixels.
    #[arg(long, value_name = "PX")]
    dedo_thred1: Option<f64>,
    /// DEDO Thred2 (seed Eq. 8), pixels.
    #[arg(long, value_name = "PX")]
    dedo_thred2: Option<f64>,
    /// Smallest DEDO response that makes an edge point.
    #[arg(long)]
    edge_threshold: Option<u16>,
    /// Smallest component, edge points (CDAMRI area filter).
    #[arg(long)]
    min_area: Option<u16>,
    /// Largest deviation of a component from the flank direction, degrees.
    #[arg(long, value_name = "DEG")]
    inclination_tolerance: Option<f64>,
    /// CDU union distance, pixels.
    #[arg(long, value_name = "PX")]
    union_distance: Option<f64>,
    /// Largest axis tilt, degrees.
    #[arg(long, value_name = "DEG")]
    max_tilt: Option<f64>,
    /// Edge points left out at each end of every flank before its line is fitted
    /// (0..=2; 2 is what `measure` asks for, 0 the device's default: about 0.5
    /// instructions a pixel more on the MCU for an included angle within 0.04 deg).
    #[arg(long, value_name = "POINTS")]
    flank_end_trim: Option<u8>,
    /// Strobe duration, microseconds.
    #[arg(long, value_name = "US")]
    strobe_us: Option<u32>,
    /// What the device looks for: a backlit silhouette (external threads) or laser
    /// stripes (internal threads).
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// Stripe mode: grey level a stripe pixel must exceed (1..=254).
    #[arg(long, value_name = "LEVEL")]
    stripe_threshold: Option<u8>,
    /// Stripe mode: brightest level a stripe must reach (> the threshold).
    #[arg(long, value_name = "LEVEL")]
    stripe_min_peak: Option<u8>,
    /// Stripe mode: shortest stripe cross-section kept, px along the column.
    #[arg(long, value_name = "PX")]
    stripe_min_width: Option<u8>,
    /// Stripe mode: longest stripe cross-section kept, px (<= 64).
    #[arg(long, value_name = "PX")]
    stripe_max_width: Option<u8>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug)]
enum RoiArg {
    Full,
    Rect(Roi),
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ModeArg {
    Silhouette,
    Stripe,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum AxisArg {
    Auto,
    Horizontal,
    Vertical,
}

fn parse_roi(s: &str) -> Result<RoiArg, String> {
    if s.eq_ignore_ascii_case("full") {
        return Ok(RoiArg::Full);
    }
    let v: Vec<u16> = s
        .split(',')
        .map(|p| p.trim().parse::<u16>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: expected X,Y,WIDTH,HEIGHT (pixels) or full"))?;
    match v[..] {
        [x, y, width, height] => Ok(RoiArg::Rect(Roi {
            x,
            y,
            width,
            height,
        })),
        _ => Err(format!("{s:?}: expected four numbers X,Y,WIDTH,HEIGHT")),
    }
}

fn parse_threshold(s: &str) -> Result<ThresholdMode, String> {
    match s {
        "otsu" => Ok(ThresholdMode::Otsu),
        "local" | "local-midpoint" => Ok(ThresholdMode::LocalMidpoint),
        _ => s
            .strip_prefix("fixed:")
            .and_then(|l| l.parse::<u8>().ok())
            .map(|level| ThresholdMode::Fixed { level })
            .ok_or_else(|| format!("{s:?}: expected otsu, local or fixed:LEVEL")),
    }
}

/// `value * scale` rounded, if it is finite and fits `T`.
fn scaled<T: TryFrom<i64>>(name: &str, value: f64, scale: f64) -> Result<T, BadInput> {
    let v = (value * scale).round();
    if !v.is_finite() || v < 0.0 || v > i64::MAX as f64 {
        return Err(BadInput(format!("--{name} {value}: out of range")));
    }
    T::try_from(v as i64).map_err(|_| BadInput(format!("--{name} {value}: out of range")))
}

impl SetArgs {
    fn apply(&self, mut c: Config) -> Result<Config, BadInput> {
        if let Some(roi) = self.roi {
            c.roi = match roi {
                RoiArg::Full => None,
                RoiArg::Rect(r) => Some(r),
            };
        }
        if let Some(t) = self.threshold {
            c.threshold = t;
        }
        if let Some(a) = self.axis {
            c.axis = match a {
                AxisArg::Auto => AxisMode::Auto,
                AxisArg::Horizontal => AxisMode::Horizontal,
                AxisArg::Vertical => AxisMode::Vertical,
            };
        }
        let v = &mut c.vision;
        if let Some(x) = self.flank_angle {
            v.flank_angle_mdeg = scaled("flank-angle", x, 1000.0)?;
        }
        if let Some(x) = self.dedo_thred1 {
            v.dedo_thred1_q8 = scaled("dedo-thred1", x, 256.0)?;
        }
        if let Some(x) = self.dedo_thred2 {
            v.dedo_thred2_q8 = scaled("dedo-thred2", x, 256.0)?;
        }
        if let Some(x) = self.edge_threshold {
            v.edge_threshold = x;
        }
        if let Some(x) = self.min_area {
            v.min_component_area = x;
        }
        if let Some(x) = self.inclination_tolerance {
            v.inclination_tolerance_mdeg = scaled("inclination-tolerance", x, 1000.0)?;
        }
        if let Some(x) = self.union_distance {
            v.union_distance_q8 = scaled("union-distance", x, 256.0)?;
        }
        if let Some(x) = self.max_tilt {
            v.max_tilt_mdeg = scaled("max-tilt", x, 1000.0)?;
        }
        if let Some(x) = self.flank_end_trim {
            v.flank_end_trim = x;
        }
        if let Some(x) = self.strobe_us {
            c.strobe_us = x;
        }
        if let Some(m) = self.mode {
            c.mode = match m {
                ModeArg::Silhouette => Mode::Silhouette,
                ModeArg::Stripe => Mode::Stripe,
            };
        }
        let st = &mut c.stripe;
        for (arg, field) in [
            (self.stripe_threshold, &mut st.threshold),
            (self.stripe_min_peak, &mut st.min_peak),
            (self.stripe_min_width, &mut st.min_width),
            (self.stripe_max_width, &mut st.max_width),
        ] {
            if let Some(x) = arg {
                *field = x;
            }
        }
        Ok(c)
    }
}

/// Runs `threadcam config`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let (config, json) = match &args.action {
        Action::Get { port, json } => (port.connect()?.get_config()?, *json),
        Action::Set(set) => {
            let mut client = set.port.connect()?;
            let new = set.apply(client.get_config()?)?;
            let info = client.info();
            new.validate(info.sensor_width, info.sensor_height)
                .map_err(|e| BadInput(format!("configuration rejected: {e}")))?;
            match client.set_config_verified(new) {
                Ok(c) => (c, set.json),
                Err(e) => {
                    // Say what the device holds after the failure, as `get` does.
                    if let threadcam_host::HostError::ConfigNotApplied {
                        holds: Some(held), ..
                    } = &e
                    {
                        print_config(held, set.json)?;
                    }
                    return Err(e.into());
                }
            }
        }
    };
    print_config(&config, json)
}

fn print_config(config: &Config, json: bool) -> anyhow::Result<()> {
    if json {
        print_json(config)
    } else {
        out!("{}", config_text(config));
        Ok(())
    }
}
