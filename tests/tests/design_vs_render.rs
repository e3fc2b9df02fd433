//! Issue 7 item 5: the optical design model (`threadcam design`, closed forms of seed
//! 001 sec. 3) against the simulator's own ray tracing (`render-internal`: forward
//! tracing of the laser plane's intersection with the thread, lit and seen through the
//! prism, every occlusion marched). For several rigs: the laser strip's visible length
//! on the wall and the whole teeth in view agree.
//!
//! The model works on the plane `Y = -r` (one radius); the renderer on the real
//! tapered, toothed surface, whose radius swings by a tooth height about the pitch
//! radius and whose visible end is cut by the crests' shadows. So agreement is to
//! about a millimetre of strip, one tooth, not to rounding.

use threadcam_hil_sim::internal::{InternalScene, render_internal};
use threadcam_internal::design::{Requirement, Structure, evaluate};

#[test]
fn design_model_and_renderer_agree_on_the_visible_strip_and_teeth() {
    let rigs = [
        InternalScene::default(),
        InternalScene {
            gamma_deg: 26.0,
            ..InternalScene::default()
        },
        InternalScene {
            d1_mm: 80.0,
            h_mm: 46.0,
            ..InternalScene::default()
        },
        InternalScene {
            coupling: threadcam_hil_sim::internal::Coupling::Tubing3_1_2,
            l_mm: 150.0,
            ..InternalScene::default()
        },
    ];
    for s in rigs {
        let structure = Structure {
            h: s.h_mm,
            l: s.l_mm,
            phi: s.phi_deg,
            d1: s.d1_mm,
            gamma: s.gamma_deg,
            f: s.f_mm,
            sx: s.sx_mm,
            sy: s.sy_mm,
            r: s.r(),
            dz: s.dz_mm,
        };
        let model = evaluate(&structure, &Requirement::default()).unwrap();
        let (_, truth) = render_internal(&s).unwrap();
        for side in &truth.sides {
            let z: Vec<f64> = side
                .points
                .iter()
                .filter(|p| p.visible)
                .map(|p| p.real_mm[2])
                .collect();
            let extent = z.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - z.iter().copied().fold(f64::INFINITY, f64::min);
            let crests = side.crests.iter().filter(|c| c.visible).count() as f64;
            println!(
                "h {} l {} d1 {} gamma {} r {:.3}: {} side: rendered strip {extent:.3} mm, \
                 model {:.3} mm; crests in view {crests}, model teeth {:.2}",
                s.h_mm,
                s.l_mm,
                s.d1_mm,
                s.gamma_deg,
                s.r(),
                side.name,
                model.strip.visible,
                model.strip.teeth
            );
            assert!(
                (extent - model.strip.visible).abs() < 1.0,
                "{} side: rendered {extent} mm vs model {} mm",
                side.name,
                model.strip.visible
            );
            assert!(
                (crests - model.strip.teeth).abs() <= 1.0,
                "{} side: {crests} crests vs {} teeth",
                side.name,
                model.strip.teeth
            );
        }
    }
}
