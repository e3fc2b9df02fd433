//! The blur step of `calibrate-internal` (issue 19 item 3) on rendered laser steps:
//! `cargo run --release -p threadcam-tests --example calib_blur_sweep [-- SEEDS]`.
//! Per (PSF, sheet, seed): the fitted PSF and sheet against the renderer's, per image
//! the measured stripe width against the closed form, Steger's `stripe_sigma_px`, and
//! the host's band factor `g` against the truth's `|a . n|`.

use threadcam_hil_sim::internal::StripeModel;
use threadcam_hil_sim::internal::calib::CalibScene;
use threadcam_tests::calib_internal::{blur_line, run_blur};

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let (mut worst_psf, mut worst_sheet) = (0.0f64, 0.0f64);
    for (psf, sheet) in [
        (0.6, 0.075),
        (1.0, 0.075),
        (1.5, 0.075),
        (1.0, 0.03),
        (1.0, 0.12),
    ] {
        for seed in 0..seeds {
            let mut s = CalibScene {
                seed,
                ..CalibScene::default()
            };
            s.rig.stripe_model = StripeModel::Psf;
            s.rig.sheet_mm = sheet;
            s.imaging.blur_px = psf;
            let o = run_blur(&s, &format!("blur-sweep-{psf}-{sheet}-{seed}"));
            println!("seed {seed}: {}", blur_line(&o));
            worst_psf = worst_psf.max((o.fit.psf_sigma_px - psf).abs());
            worst_sheet = worst_sheet.max((o.fit.sheet_mm - sheet).abs());
        }
    }
    println!("worst |psf error| {worst_psf:.4} px, worst |sheet error| {worst_sheet:.5} mm");
}
