//! A grey-level image as f32 (0..255 for 8-bit input), with the few filters the
//! detectors need. All accessors are bounds-checked (clamped to the border).

use super::DetectError;
use std::path::Path;

/// Grey image, row-major f32, grey levels (8-bit scale).
#[derive(Clone, Debug)]
pub struct GreyF32 {
    w: usize,
    h: usize,
    data: Vec<f32>,
}

impl GreyF32 {
    /// From raw values (row-major); `None` if the length is not `w * h`.
    pub fn from_vec(w: usize, h: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == w * h).then_some(GreyF32 { w, h, data })
    }

    /// From an 8-bit grey image.
    pub fn from_luma8(img: &image::GrayImage) -> Self {
        GreyF32 {
            w: img.width() as usize,
            h: img.height() as usize,
            data: img.as_raw().iter().map(|v| *v as f32).collect(),
        }
    }

    /// From any decoded image (colour converted to luma; 16-bit and float scaled to
    /// 0..255).
    pub fn from_dynamic(img: &image::DynamicImage) -> Self {
        let l = img.to_luma32f();
        GreyF32 {
            w: l.width() as usize,
            h: l.height() as usize,
            data: l.as_raw().iter().map(|v| v * 255.0).collect(),
        }
    }

    /// Reads and decodes an image file.
    pub fn open(path: &Path) -> Result<Self, DetectError> {
        let file = crate::files::open_regular(path).map_err(|e| DetectError::Unreadable {
            detail: match e {
                crate::files::FileError::NotRegular { kind, .. } => {
                    format!("not a regular file (a {kind}); give an image file")
                }
                crate::files::FileError::Io { source, .. } => source.to_string(),
                other => other.to_string(),
            },
        })?;
        let reader = image::ImageReader::new(std::io::BufReader::new(file))
            .with_guessed_format()
            .map_err(|e| DetectError::Unreadable {
                detail: e.to_string(),
            })?;
        let img = reader.decode().map_err(|e| DetectError::Unreadable {
            detail: e.to_string(),
        })?;
        Ok(Self::from_dynamic(&img))
    }

    /// Width, px.
    pub fn width(&self) -> usize {
        self.w
    }
    /// Height, px.
    pub fn height(&self) -> usize {
        self.h
    }

    /// Value at (x, y), clamped to the image.
    #[inline]
    pub fn get(&self, x: isize, y: isize) -> f32 {
        let xi = x.clamp(0, self.w as isize - 1) as usize;
        let yi = y.clamp(0, self.h as isize - 1) as usize;
        self.data.get(yi * self.w + xi).copied().unwrap_or(0.0)
    }

    /// Bilinear interpolation at (x, y) (pixel centres at integers), clamped.
    pub fn bilinear(&self, x: f64, y: f64) -> f64 {
        let x0 = x.floor();
        let y0 = y.floor();
        let (fx, fy) = (x - x0, y - y0);
        let (xi, yi) = (x0 as isize, y0 as isize);
        let a = self.get(xi, yi) as f64;
        let b = self.get(xi + 1, yi) as f64;
        let c = self.get(xi, yi + 1) as f64;
        let d = self.get(xi + 1, yi + 1) as f64;
        a * (1.0 - fx) * (1.0 - fy) + b * fx * (1.0 - fy) + c * (1.0 - fx) * fy + d * fx * fy
    }

    /// Separable Gaussian blur (sigma px, kernel radius ceil(3 sigma)), border clamped.
    pub fn gaussian(&self, sigma: f64) -> GreyF32 {
        if sigma <= 0.0 {
            return self.clone();
        }
        let r = (3.0 * sigma).ceil() as isize;
        let k: Vec<f32> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let sum: f32 = k.iter().sum();
        let k: Vec<f32> = k.iter().map(|v| v / sum).collect();
        let mut tmp = vec![0.0f32; self.w * self.h];
        for y in 0..self.h {
            for x in 0..self.w {
                let mut acc = 0.0;
                for (t, kv) in k.iter().enumerate() {
                    acc += kv * self.get(x as isize + t as isize - r, y as isize);
                }
                if let Some(o) = tmp.get_mut(y * self.w + x) {
                    *o = acc;
                }
            }
        }
        let t = GreyF32 {
            w: self.w,
            h: self.h,
            data: tmp,
        };
        let mut out = vec![0.0f32; self.w * self.h];
        for y in 0..self.h {
            for x in 0..self.w {
                let mut acc = 0.0;
                for (s, kv) in k.iter().enumerate() {
                    acc += kv * t.get(x as isize, y as isize + s as isize - r);
                }
                if let Some(o) = out.get_mut(y * self.w + x) {
                    *o = acc;
                }
            }
        }
        GreyF32 {
            w: self.w,
            h: self.h,
            data: out,
        }
    }

    /// Separable max filter over a (2r+1)^2 window.
    pub fn max_filter(&self, r: usize) -> GreyF32 {
        let r = r as isize;
        let pass = |src: &GreyF32, horizontal: bool| -> GreyF32 {
            let mut out = vec![0.0f32; src.w * src.h];
            for y in 0..src.h {
                for x in 0..src.w {
                    let mut m = f32::MIN;
                    for d in -r..=r {
                        let v = if horizontal {
                            src.get(x as isize + d, y as isize)
                        } else {
                            src.get(x as isize, y as isize + d)
                        };
                        m = m.max(v);
                    }
                    if let Some(o) = out.get_mut(y * src.w + x) {
                        *o = m;
                    }
                }
            }
            GreyF32 {
                w: src.w,
                h: src.h,
                data: out,
            }
        };
        pass(&pass(self, true), false)
    }

    /// Box mean over a (2r+1)^2 window (summed-area table), border clamped to the image.
    pub fn box_mean(&self, r: usize) -> GreyF32 {
        let (w, h) = (self.w, self.h);
        let mut sat = vec![0.0f64; (w + 1) * (h + 1)];
        for y in 0..h {
            let mut row = 0.0;
            for x in 0..w {
                row += self.get(x as isize, y as isize) as f64;
                let above = sat.get(y * (w + 1) + x + 1).copied().unwrap_or(0.0);
                if let Some(o) = sat.get_mut((y + 1) * (w + 1) + x + 1) {
                    *o = above + row;
                }
            }
        }
        let s = |x: usize, y: usize| sat.get(y * (w + 1) + x).copied().unwrap_or(0.0);
        let mut out = vec![0.0f32; w * h];
        for y in 0..h {
            let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
            for x in 0..w {
                let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
                let n = ((x1 - x0) * (y1 - y0)) as f64;
                let v = (s(x1, y1) - s(x0, y1) - s(x1, y0) + s(x0, y0)) / n;
                if let Some(o) = out.get_mut(y * w + x) {
                    *o = v as f32;
                }
            }
        }
        GreyF32 { w, h, data: out }
    }
}
