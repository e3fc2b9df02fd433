//! Helpers of `input_guard.rs`: the files its tests feed the CLI (seeded noise
//! images, calibrations, a PNG that is all header) and a run of `threadcam` with a
//! deadline.
#![allow(dead_code)]

use crate::common;
use std::path::Path;
use std::time::{Duration, Instant};

pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Uniform grey noise, seeded (xorshift).
pub fn noise(path: &Path, w: u32, h: u32, seed: u64) {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let img = image::GrayImage::from_fn(w, h, |_, _| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        image::Luma([(s >> 56) as u8])
    });
    img.save(path).unwrap();
}

pub fn one_line(err: &str) {
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
}

pub fn scale_calibration(path: &Path, size: Option<(u32, u32)>) {
    let mut cal = serde_json::json!({
        "homography": [1.0 / 0.03, 0.0, 0.0, 0.0, 1.0 / 0.03, 0.0, 0.0, 0.0, 1.0],
    });
    if let Some((w, h)) = size {
        cal["image_size"] = serde_json::json!([w, h]);
    }
    std::fs::write(path, cal.to_string()).unwrap();
}

/// Runs threadcam with a deadline: (exit code, stderr), or panics on a hang.
pub fn threadcam_within(args: &[&str], limit: Duration) -> (Option<i32>, String) {
    let mut child = std::process::Command::new(common::bin("threadcam"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status.code(), err);
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("threadcam {args:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A PNG whose header declares `w` x `h` 8-bit grey pixels and holds almost none (one
/// short IDAT chunk: a zlib stream of one zero byte, stored).
pub fn png_header_only(path: &Path, w: u32, h: u32) {
    fn crc(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    out.extend_from_slice(&13u32.to_be_bytes());
    out.extend_from_slice(&ihdr);
    out.extend_from_slice(&crc(&ihdr).to_be_bytes());
    // zlib: header 78 01, one stored block of 1 byte (0), Adler-32 of it (1).
    let idat: &[u8] = b"IDAT\x78\x01\x01\x01\x00\xfe\xff\x00\x00\x01\x00\x01";
    out.extend_from_slice(&((idat.len() - 4) as u32).to_be_bytes());
    out.extend_from_slice(idat);
    out.extend_from_slice(&crc(idat).to_be_bytes());
    out.extend_from_slice(&0u32.to_be_bytes());
    out.extend_from_slice(b"IEND");
    out.extend_from_slice(&crc(b"IEND").to_be_bytes());
    std::fs::write(path, out).unwrap();
}
