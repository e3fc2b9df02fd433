//! Image files through the firmware's vision pipeline, in-process: the very code the
//! device runs, fed one row at a time.
//!
//! ```text
//! file ─► image::open ─► 8-bit grey ─► Pipeline<MAX_WIDTH>::begin / push_row / finish ─► Vision
//! ```
//!
//! Grey conversion: grey images (8 or 16 bit) through `image`'s `into_luma8` (16-bit
//! levels scaled to 8 bits), except 16-bit grey data that uses only 9 to 12 bits (a
//! 10- or 12-bit sensor's data in a 16-bit file: [`low_bit_depth`]), which is scaled
//! from its real depth; colour images (with or without alpha, 8 or 16 bit)
//! first to 8-bit RGB, then the firmware's integer weighted average
//! [`threadcam_firmware::vision::grey::rgb_to_grey`] (BT.601, 77/150/29), the same as the
//! device applies to an RGB sensor.

use image::{DynamicImage, GrayImage};
use std::path::Path;
use threadcam_firmware::vision::grey::rgb_to_grey;
use threadcam_firmware::vision::pipeline::Pipeline;
use threadcam_protocol::{AxisMode, Config, Roi, Vision};

/// Widest image row the in-process pipeline takes, px (the seed's 5480 px sensor).
/// The boxed pipeline costs [`Pipeline::<MAX_WIDTH>::RAM_BYTES`] of heap.
pub const MAX_WIDTH: usize = 5480;

/// Why an image cannot be run through the pipeline. All are bad input (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file cannot be read or decoded.
    #[error("{path}: {reason}")]
    Unreadable {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The image is wider than [`MAX_WIDTH`], taller than a row index allows, or empty.
    #[error("image size {width}x{height} not usable (width 1..={max_width}, height 1..=65535)", max_width = MAX_WIDTH)]
    Size {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// The calibration was made for images of another size: its pixels are not this
    /// image's (issue 18 item 8).
    #[error(
        "image size {width}x{height} does not match the calibration's image_size {cal_width}x{cal_height}"
    )]
    CalibrationSize {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// The calibration's width, px.
        cal_width: u32,
        /// The calibration's height, px.
        cal_height: u32,
    },
    /// The pipeline refused the frame geometry.
    #[error("the vision pipeline refuses a {width} px wide frame (too narrow for its kernels)")]
    Refused {
        /// Width, px.
        width: u32,
    },
}

/// Reads an image file (PNG, TIFF, BMP, JPEG; 8 or 16 bit; grey or colour) as 8-bit
/// grey (module doc for the conversion).
pub fn load_grey(path: &Path) -> Result<GrayImage, ImageError> {
    let unreadable = |reason: String| ImageError::Unreadable {
        path: path.display().to_string(),
        reason,
    };
    // A FIFO or a device would block or stream forever: regular files only.
    let file = crate::files::open_regular(path).map_err(|e| match e {
        crate::files::FileError::NotRegular { kind, .. } => {
            unreadable(format!("not a regular file (a {kind}); give an image file"))
        }
        crate::files::FileError::Io { source, .. } => unreadable(source.to_string()),
        other => unreadable(other.to_string()),
    })?;
    if file.metadata().map(|m| m.len()).unwrap_or(0) == 0 {
        return Err(unreadable("empty file".into()));
    }
    let img = image::ImageReader::new(std::io::BufReader::new(file))
        .with_guessed_format()
        .map_err(|e| unreadable(e.to_string()))?
        .decode()
        .map_err(|e| match e {
            // Say what the file declares: the limit alone does not tell the user why.
            image::ImageError::Limits(_) => {
                let declared = image::ImageReader::open(path)
                    .ok()
                    .and_then(|r| r.with_guessed_format().ok())
                    .and_then(|r| r.into_dimensions().ok());
                match declared {
                    Some((w, h)) => unreadable(format!(
                        "{e}: the file declares {w}x{h} px, more than the decoder's memory limit allows"
                    )),
                    None => unreadable(e.to_string()),
                }
            }
            e => unreadable(e.to_string()),
        })?;
    Ok(to_grey(img))
}

/// 8-bit grey from any decoded image (module doc).
pub fn to_grey(img: DynamicImage) -> GrayImage {
    if let DynamicImage::ImageLuma16(g) = &img {
        let max = g.as_raw().iter().copied().max().unwrap_or(0);
        if let Some(bits) = low_bit_depth(max) {
            let full = f64::from((1u32 << bits) - 1);
            let (w, h) = g.dimensions();
            let px = g
                .as_raw()
                .iter()
                .map(|&v| (f64::from(v) * 255.0 / full).round() as u8)
                .collect();
            return GrayImage::from_raw(w, h, px).unwrap_or_default();
        }
    }
    if img.color().has_color() {
        let rgb = img.into_rgb8();
        let (w, h) = rgb.dimensions();
        let pixels = rgb.pixels().map(|p| rgb_to_grey(&p.0)).collect();
        GrayImage::from_raw(w, h, pixels).unwrap_or_default()
    } else {
        img.into_luma8()
    }
}

/// The real bit depth of 16-bit grey data whose largest value is `max`, when it is
/// 9 to 12 bits (a 10- or 12-bit sensor's data in a 16-bit file): scaled from 16 bits
/// its levels would be 16 times too low (12-bit full scale is 16 of 255) and the
/// thread would have no contrast. `None` for data using more than 12 bits (scaled
/// from 16 bits as usual) or 8 bits or fewer (taken as 16-bit data that is dark).
pub fn low_bit_depth(max: u16) -> Option<u32> {
    let bits = 16 - max.leading_zeros();
    (9..=12).contains(&bits).then_some(bits)
}

/// Whether the pipeline takes a `w` x `h` frame (the checks of [`run`], no pixels
/// processed): an image injected into a device is refused as the in-process run would
/// refuse it (exit 2), not measured as an empty frame (exit 3).
pub fn check_geometry(w: u32, h: u32) -> Result<(), ImageError> {
    let size = ImageError::Size {
        width: w,
        height: h,
    };
    if w == 0 || h == 0 || w as usize > MAX_WIDTH {
        return Err(size);
    }
    let (Ok(width), Ok(height)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(size);
    };
    let mut p: Box<Pipeline<MAX_WIDTH>> = Box::new(Pipeline::new());
    p.begin(
        &Config::default(),
        Roi {
            x: 0,
            y: 0,
            width,
            height,
        },
    )
    .map(|_| ())
    .map_err(|_| ImageError::Refused { width: w })
}

/// Runs the device pipeline over the whole image, row by row, with the default
/// configuration, the given axis mode and the flank end trim the host measures with
/// ([`threadcam_protocol::config::MEASURING_FLANK_END_TRIM`]).
pub fn run(img: &GrayImage, axis: AxisMode) -> Result<Vision, ImageError> {
    let (w, h) = img.dimensions();
    let size = ImageError::Size {
        width: w,
        height: h,
    };
    if w == 0 || h == 0 || w as usize > MAX_WIDTH {
        return Err(size);
    }
    let (Ok(width), Ok(height)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(size);
    };
    let mut config = Config {
        axis,
        ..Config::default()
    };
    config.vision.flank_end_trim = threadcam_protocol::config::MEASURING_FLANK_END_TRIM;
    let mut p: Box<Pipeline<MAX_WIDTH>> = Box::new(Pipeline::new());
    p.begin(
        &config,
        Roi {
            x: 0,
            y: 0,
            width,
            height,
        },
    )
    .map_err(|_| ImageError::Refused { width: w })?;
    for (y, row) in img.as_raw().chunks_exact(w as usize).enumerate() {
        // y < height <= u16::MAX.
        p.push_row(y as u16, row);
    }
    let mut v = Vision::default();
    p.finish(&mut v);
    Ok(v)
}
