//! The command line's names and help for the library's choice enums (the library's
//! types carry no clap derive; these are the names `--view`, `--hand`, `--blur-model`,
//! `--stripe-model` and `--coupling` accept, as the enums' serde names).

use clap::ValueEnum;
use clap::builder::PossibleValue;

use crate::internal::{Coupling, StripeModel};
use crate::render::{BlurModel, Hand, View};

impl ValueEnum for View {
    fn value_variants<'a>() -> &'a [Self] {
        &[View::Flat, View::Telecentric, View::Pinhole]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            View::Flat => PossibleValue::new("flat")
                .help("The axial section as a plane object (the old model; flat templates)"),
            View::Telecentric => PossibleValue::new("telecentric").help(
                "The 3-D helical thread through a telecentric lens (the default: the seed's optics)",
            ),
            View::Pinhole => PossibleValue::new("pinhole").help(
                "The 3-D helical thread through a pinhole camera at `camera_distance_mm`",
            ),
        })
    }
}

impl ValueEnum for Hand {
    fn value_variants<'a>() -> &'a [Self] {
        &[Hand::Right, Hand::Left]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            Hand::Right => PossibleValue::new("right")
                .help("Right-handed (the usual thread): `hand = +1` in the helix formula"),
            Hand::Left => PossibleValue::new("left").help("Left-handed: `hand = -1`"),
        })
    }
}

impl ValueEnum for BlurModel {
    fn value_variants<'a>() -> &'a [Self] {
        &[BlurModel::Distance, BlurModel::Psf]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            BlurModel::Distance => PossibleValue::new("distance").help(
                "`Phi(d / sigma)` of the signed distance `d` to the outline: the exact blur of \
                 a straight edge (the default; every frame as it was)",
            ),
            BlurModel::Psf => PossibleValue::new("psf").help(
                "The outline's transmittance convolved with the isotropic Gaussian PSF of sigma \
                 `--blur-px` in the image plane, at the pixel centre: the lens's blur, exact at \
                 corners and narrow roots (slower)",
            ),
        })
    }
}

impl ValueEnum for StripeModel {
    fn value_variants<'a>() -> &'a [Self] {
        &[StripeModel::Distance, StripeModel::Psf]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            StripeModel::Distance => PossibleValue::new("distance").help(
                "A Gaussian of the pixel's distance to the projected centre line, sigma \
                 `hypot(stripe_width_px, blur_px)` (the renderer before issue 19): its ridge \
                 lies on the centre line however the line curves",
            ),
            StripeModel::Psf => PossibleValue::new("psf").help(
                "The lit band on the surface imaged through a Gaussian PSF: the \
                 ridge of a curved stripe moves towards its centre of curvature as optics move \
                 it. `render-internal`'s default",
            ),
        })
    }
}

impl ValueEnum for Coupling {
    fn value_variants<'a>() -> &'a [Self] {
        &[Coupling::Tubing2_7_8, Coupling::Tubing3_1_2]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            Coupling::Tubing2_7_8 => {
                PossibleValue::new("2-7/8").help("2-7/8 in EUE tubing coupling (upset OD 3.094 in)")
            }
            Coupling::Tubing3_1_2 => {
                PossibleValue::new("3-1/2").help("3-1/2 in EUE tubing coupling (upset OD 3.750 in)")
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every name the command line takes is the value's serde name, and back.
    #[test]
    fn names_match_the_serde_names() {
        fn check<T: ValueEnum + serde::Serialize + serde::de::DeserializeOwned + PartialEq>() {
            for v in T::value_variants() {
                let name = v.to_possible_value().expect("named").get_name().to_string();
                assert_eq!(serde_json::to_value(v).expect("serialises"), name.as_str());
                assert!(T::from_str(&name, false).is_ok_and(|w| w == *v), "{name}");
            }
        }
        check::<View>();
        check::<Hand>();
        check::<BlurModel>();
        check::<StripeModel>();
        check::<Coupling>();
    }
}
