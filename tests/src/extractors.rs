//! The extractor names the sweeps and probes take on their command lines (one
//! spelling for all of them).

use threadcam_internal::{CentreMode, Extractor, StegerOptions};

/// Steger's centre mode by its name: `normal`, `gaussramp`, `ghost`, `rigghost`,
/// `hessian`.
pub fn centre_mode(name: &str) -> Option<CentreMode> {
    Some(match name {
        "normal" => CentreMode::Normal,
        "gaussramp" => CentreMode::GaussRamp,
        "ghost" => CentreMode::Ghost,
        "rigghost" => CentreMode::RigGhost,
        "hessian" => CentreMode::Hessian,
        _ => return None,
    })
}

/// An extractor by its name: `device` (the device's, default parameters) or a
/// [`centre_mode`] name (Steger in that mode).
pub fn extractor_named(name: &str) -> Option<Extractor> {
    if name == "device" {
        return Some(Extractor::Device(
            threadcam_protocol::config::StripeParams::default(),
        ));
    }
    centre_mode(name).map(|mode| {
        Extractor::Steger(StegerOptions {
            mode,
            ..StegerOptions::default()
        })
    })
}

/// The first extractor named among `args`, else Steger's default; with `forward`
/// among them, Steger's centres take the forward model of the band
/// (`--blur-model forward`) instead of the local rule.
pub fn extractor_in(args: &[String]) -> Extractor {
    let e = args
        .iter()
        .find_map(|a| extractor_named(a))
        .unwrap_or(Extractor::Steger(StegerOptions::default()));
    match e {
        Extractor::Steger(o) if args.iter().any(|a| a == "forward") => {
            Extractor::Steger(StegerOptions {
                blur_model: threadcam_internal::blur::BlurModel::Forward,
                ..o
            })
        }
        e => e,
    }
}
