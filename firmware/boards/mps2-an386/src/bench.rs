//! Boot-time measurements, printed on the console, that do not depend on host speed
//! when QEMU runs with `-icount shift=0` (one instruction = 1 ns of virtual time, so
//! SysTick at 25 MHz ticks once per 40 instructions).
//!
//! - `calib`: a loop of exactly 2 instructions per iteration (`subs`, `bne`) run for
//!   [`CALIB_ITERATIONS`]: instructions per SysTick tick, measured, not assumed.
//! - `link`: what the link costs the device for the largest request, an `InjectRow`
//!   of [`LINK_ROW_PX`] grey pixels (one 4 KiB segment): the frame decoder (copy into
//!   its buffer, COBS decode in place, CRC-32 check), the postcard decode of the
//!   request, and, separately, the CRC-32 alone.
//! - `row`: the device's per-row work on injected/sensor rows as it stands
//!   (`FrameStatsAccumulator::push_row`, the histogram of the ROI) over
//!   [`BENCH_ROWS`] rows of [`MAX_FRAME_WIDTH`] pixels.
//!
//! Figures are QEMU instructions, not Cortex-M4 cycles (no pipeline, wait-state or
//! bus model): a lower bound on cycles for code running from zero-wait-state memory.

use crate::clock::Clock;
use core::fmt::Write;
use core::hint::black_box;
use threadcam_firmware::MAX_FRAME_WIDTH;
use threadcam_firmware::vision::frame_stats::FrameStatsAccumulator;
use threadcam_protocol::frame::{CRC32, FeedResult};
use threadcam_protocol::message::{Pixels, Request, RequestBody, RowSegment};
use threadcam_protocol::{
    FrameDecoder, MAX_ENCODED_FRAME_LEN, Roi, decode_request, encode_request,
};

/// Pixels of the row segment of the link benchmark (the protocol's largest segment).
pub const LINK_ROW_PX: usize = threadcam_protocol::message::MAX_ROW_SEGMENT_BYTES;

/// Iterations of the calibration loop (2 instructions each).
pub const CALIB_ITERATIONS: u32 = 1_000_000;
/// Rows of the row benchmark.
pub const BENCH_ROWS: u16 = 16;

/// Runs `iterations` of a 2-instruction loop.
#[inline(never)]
fn two_instruction_loop(iterations: u32) {
    if iterations == 0 {
        return;
    }
    // SAFETY: register-only loop: no memory access, no stack, flags clobbered (the
    // default for `asm!`).
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, #1",
            "bne 2b",
            n = inout(reg) iterations => _,
            options(nomem, nostack),
        );
    }
}

/// Runs the benchmarks and prints one line each on `out`.
pub fn run(clock: &Clock, out: &mut impl Write) {
    let t0 = clock.now();
    two_instruction_loop(black_box(CALIB_ITERATIONS));
    let calib_ticks = clock.now() - t0;
    let _ = writeln!(
        out,
        "bench calib: insns={} ticks={}",
        2 * u64::from(CALIB_ITERATIONS),
        calib_ticks
    );

    link(clock, out);
    frame_stats(clock, out);
}

/// The row statistics benchmark. Not inlined, like [`link`]: the two benchmarks'
/// buffers are never on the stack together (the boot benchmarks must fit the stack
/// the device gets: `main` prints their high-water mark before it repaints).
#[inline(never)]
fn frame_stats(clock: &Clock, out: &mut impl Write) {
    let width = MAX_FRAME_WIDTH as u16;
    let mut row = [0u8; MAX_FRAME_WIDTH];
    let mut acc = FrameStatsAccumulator::new(Roi {
        x: 0,
        y: 0,
        width,
        height: BENCH_ROWS,
    });
    let mut ticks = 0;
    for y in 0..BENCH_ROWS {
        // A different, busy grey pattern per row (so no bin stays hot in a way real
        // frames would not).
        for (x, p) in row.iter_mut().enumerate() {
            *p = ((x as u32).wrapping_mul(7) ^ u32::from(y).wrapping_mul(13)) as u8;
        }
        let t = clock.now();
        acc.push_row(y, black_box(&row));
        ticks += clock.now() - t;
    }
    let stats = black_box(acc.finish());
    let _ = writeln!(
        out,
        "bench row: stage=frame_stats width={} rows={} ticks={} pixels={}",
        width, BENCH_ROWS, ticks, stats.pixels
    );
}

#[inline(never)]
fn link(clock: &Clock, out: &mut impl Write) {
    let mut pixels = [0u8; LINK_ROW_PX];
    for (x, p) in pixels.iter_mut().enumerate() {
        // Includes zeros, as real rows do (COBS has work to do).
        *p = (x as u32).wrapping_mul(37) as u8;
    }
    let req = Request {
        id: 0x1234_5678,
        body: RequestBody::InjectRow(RowSegment {
            row: 7,
            offset: 0,
            pixels: Pixels(&pixels),
        }),
    };
    // The encoded frame: the segment, its COBS overhead (1 in 254) and the header.
    let mut wire = [0u8; LINK_ROW_PX + LINK_ROW_PX / 254 + 64];
    let Ok(n) = encode_request(&req, &mut wire) else {
        let _ = writeln!(out, "bench link: encode failed");
        return;
    };
    // The device's decoder type (its buffer the largest frame).
    let mut decoder = FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new();
    let t0 = clock.now();
    let ok = match decoder.feed(black_box(wire.get(..n).unwrap_or(&[]))) {
        FeedResult::Frame { .. } => {
            matches!(decode_request(decoder.payload()), Ok(r) if r.id == req.id)
        }
        _ => false,
    };
    let decode_ticks = clock.now() - t0;
    let t1 = clock.now();
    let crc = black_box(CRC32.checksum(black_box(&pixels)));
    let crc_ticks = clock.now() - t1;
    let _ = writeln!(
        out,
        "bench link: frame_bytes={n} pixels={LINK_ROW_PX} decode_ticks={decode_ticks} crc_ticks={crc_ticks} ok={} crc={crc:#010x}",
        u8::from(ok)
    );
}
