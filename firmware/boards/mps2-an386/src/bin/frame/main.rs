//! `threadcam-mps2-an386-frame`: the whole-frame harness of the mps2-an386 board.
//!
//! A second image of the board crate, not the shipped firmware (whose flash and RAM
//! budgets it leaves alone): it reads one grey frame of any size the device takes
//! (up to 5480 x 4096) from a host file through semihosting, row by row, into the very
//! calls the device makes for an injected row (`FrameStatsAccumulator::push_row`,
//! then the engine's `push_row`; at the end the accumulator's and the engine's
//! `finish`), times each call on SysTick, and writes the times and the frame's
//! `Features` back to a host file. No UART, no protocol decoding: what is counted is
//! the device's per-row work on a frame of the real size.
//!
//! ```text
//!  host file ══ SYS_READ (row) ══► ROW ─► stats push_row ─► engine push_row   x height
//!                                          │ ticks            │ ticks
//!  host file ◄═ SYS_WRITE ═════════ per row: (stats, push_row) ticks ◄──────┘
//!            ◄═ SYS_WRITE ═════════ finish ticks, Features (encoded as on the link)
//!  console (UART1) ◄── calibration, memory, one `frame:` summary line
//! ```
//!
//! Run as `qemu-system-arm -machine mps2-an386 ... -icount shift=0
//! -semihosting-config enable=on,target=native,arg=frame,arg=IN,arg=OUT -serial null
//! -serial stdio -kernel threadcam-mps2-an386-frame` (`tests/tests/qemu_frame.rs`
//! writes IN and reads OUT). Under `-icount shift=0` one SysTick tick is 40
//! instructions (the `bench calib:` line measures it).
//!
//! File formats, all integers little-endian:
//!
//! ```text
//!  IN:  b"TCFRAME1", u16 width, u16 height, u32 n, n bytes: a SetConfig request frame
//!       (the protocol's framing, both delimiters), width x height grey bytes by rows
//!  OUT: b"TCFOUT01", u16 width, u16 height, per row: u32 stats ticks, u32 push_row
//!       ticks; u32 stats finish ticks, u32 engine finish ticks, u32 n, n bytes: the
//!       Features response frame (id 0), as the device encodes it
//! ```

#![no_std]
#![no_main]
#![deny(unsafe_op_in_unsafe_fn)]

#[allow(dead_code)]
#[path = "../../bench.rs"]
mod bench;
#[allow(dead_code)]
#[path = "../../clock.rs"]
mod clock;
#[allow(dead_code)]
#[path = "../../memory.rs"]
mod memory;
#[allow(dead_code)]
#[path = "../../mmio.rs"]
mod mmio;
mod semihost;
#[allow(dead_code)]
#[path = "../../uart.rs"]
mod uart;

use core::fmt::Write;
use cortex_m_rt::{ExceptionFrame, entry, exception};
use threadcam_firmware::device::DevicePipeline;
use threadcam_firmware::vision::frame_stats::FrameStatsAccumulator;
use threadcam_firmware::{MAX_FRAME_HEIGHT, MAX_FRAME_WIDTH};
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{RequestBody, Response, ResponseBody};
use threadcam_protocol::{
    Config, Features, FrameSource, FrameStats, MAX_ENCODED_FRAME_LEN, Mode, Roi, StripePageRef,
    StripeSummary, ThresholdMode, Vision, decode_request, encode_response,
};

/// Magic of the input file.
const IN_MAGIC: &[u8; 8] = b"TCFRAME1";
/// Magic of the output file.
const OUT_MAGIC: &[u8; 8] = b"TCFOUT01";
/// Longest configuration frame taken (a `SetConfig` request is about 100 B).
const CONFIG_FRAME_MAX: usize = 512;
/// Longest command line (the harness name and two paths).
const CMDLINE_MAX: usize = 512;
/// Pairs of back-to-back clock reads timed for the stopwatch's own cost.
const TIMER_PAIRS: u32 = 1000;

/// Why the harness stopped.
#[derive(Clone, Copy, Debug)]
enum Failure {
    Cmdline,
    Input(semihost::Error),
    Output(semihost::Error),
    Magic,
    Size { width: u16, height: u16 },
    ConfigFrame,
    Config,
    Encode,
}

impl core::fmt::Display for Failure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Failure::Cmdline => f.write_str("no \"frame IN OUT\" semihosting command line"),
            Failure::Input(e) => write!(f, "reading the input file: {e:?}"),
            Failure::Output(e) => write!(f, "writing the output file: {e:?}"),
            Failure::Magic => f.write_str("the input file does not start with TCFRAME1"),
            Failure::Size { width, height } => write!(f, "frame {width} x {height} not taken"),
            Failure::ConfigFrame => f.write_str("no SetConfig request frame in the input"),
            Failure::Config => f.write_str("the configuration does not fit the frame"),
            Failure::Encode => f.write_str("the Features do not encode"),
        }
    }
}

impl From<semihost::Error> for Failure {
    fn from(e: semihost::Error) -> Self {
        Failure::Input(e)
    }
}

/// Empty features, filled in place after the frame (in `.data`: `Option::None`
/// of the axis is a niche value, not zero; the harness's flash is not budgeted).
const NO_FEATURES: Features = Features {
    frame_id: 0,
    source: FrameSource::Sensor,
    width: 0,
    height: 0,
    roi: Roi {
        x: 0,
        y: 0,
        width: 0,
        height: 0,
    },
    stats: FrameStats {
        pixels: 0,
        min: 0,
        max: 0,
        mean_q8: 0,
        otsu_threshold: 0,
        histogram: [0; threadcam_protocol::features::HISTOGRAM_BINS],
    },
    threshold: 0,
    mode: Mode::Silhouette,
    vision: Vision::EMPTY,
    stripe: StripeSummary::ZERO,
};

#[entry]
fn main() -> ! {
    // As in the device image: the engine (about 125 KiB) and the features in statics.
    static mut ENGINE: DevicePipeline = DevicePipeline::new();
    static mut ROW: [u8; MAX_FRAME_WIDTH] = [0; MAX_FRAME_WIDTH];
    static mut FEATURES: Features = NO_FEATURES;
    static mut TX: [u8; MAX_ENCODED_FRAME_LEN] = [0; MAX_ENCODED_FRAME_LEN];

    let Some(cp) = cortex_m::Peripherals::take() else {
        // Cannot happen: `main` is the only taker.
        loop {
            cortex_m::asm::nop();
        }
    };
    let clock = clock::Clock::start(cp.SYST);
    // SAFETY: UART1 is the console, used by `main` only (and the panic handler).
    let mut console = unsafe { uart::CmsdkUart::new(uart::UART1_BASE, 115_200) };
    let _ = writeln!(
        console,
        "threadcam mps2-an386 frame harness: firmware {}.{}.{}",
        threadcam_firmware::FIRMWARE_VERSION.major,
        threadcam_firmware::FIRMWARE_VERSION.minor,
        threadcam_firmware::FIRMWARE_VERSION.patch,
    );
    let _ = writeln!(console, "memory: {}", memory::layout());
    bench::run(&clock, &mut console);
    memory::repaint_free_stack();
    let code = match run(&clock, &mut console, ENGINE, ROW, FEATURES, TX) {
        Ok(()) => cortex_m_semihosting::debug::EXIT_SUCCESS,
        Err(e) => {
            let _ = writeln!(console, "frame harness: failed: {e}");
            cortex_m_semihosting::debug::EXIT_FAILURE
        }
    };
    cortex_m_semihosting::debug::exit(code);
    loop {
        cortex_m::asm::nop();
    }
}

/// Reads the frame, runs it, writes the results. Not inlined: its stack is measured
/// apart from the boot benchmarks'.
#[inline(never)]
fn run(
    clock: &clock::Clock,
    console: &mut uart::CmsdkUart,
    engine: &mut DevicePipeline,
    row: &mut [u8; MAX_FRAME_WIDTH],
    features: &mut Features,
    tx: &mut [u8; MAX_ENCODED_FRAME_LEN],
) -> Result<(), Failure> {
    // "frame IN OUT"
    let mut cmdline = [0u8; CMDLINE_MAX];
    let n = semihost::cmdline(&mut cmdline).map_err(|_| Failure::Cmdline)?;
    let mut args = cmdline.get(..n).unwrap_or(&[]).split(|&b| b == b' ');
    let (Some(_), Some(input), Some(output)) = (args.next(), args.next(), args.next()) else {
        return Err(Failure::Cmdline);
    };
    let mut path = [0u8; CMDLINE_MAX];
    let mut input = semihost::open(nul_terminated(input, &mut path)?, false)?;
    let mut output =
        semihost::open(nul_terminated(output, &mut path)?, true).map_err(Failure::Output)?;

    let mut head = [0u8; 16];
    input.read_exact(&mut head)?;
    let word = |i: usize| head.get(i..i + 4).map_or(0, le32);
    if head.get(..8) != Some(IN_MAGIC.as_slice()) {
        return Err(Failure::Magic);
    }
    let (width, height) = (word(8) as u16, (word(8) >> 16) as u16);
    let config_len = word(12) as usize;
    if width == 0
        || height == 0
        || usize::from(width) > MAX_FRAME_WIDTH
        || usize::from(height) > MAX_FRAME_HEIGHT
    {
        return Err(Failure::Size { width, height });
    }
    let config = read_config(&mut input, config_len)?;
    config
        .validate(width, height)
        .map_err(|_| Failure::Config)?;
    let roi = config.roi.unwrap_or(Roi {
        x: 0,
        y: 0,
        width,
        height,
    });

    let timer_ticks = timer_cost(clock);
    output.write_all(OUT_MAGIC).map_err(Failure::Output)?;
    let size = u32::from(width) | u32::from(height) << 16;
    output
        .write_all(&size.to_le_bytes())
        .map_err(Failure::Output)?;

    // What the device does for an injected frame (frames.rs `start_frame`,
    // injection.rs `inject_row`, frames.rs `finish_frame`), timed call by call.
    let mut accumulator = FrameStatsAccumulator::new(roi);
    engine.begin(&config, roi).map_err(|_| Failure::Config)?;
    let frame_row = row.get_mut(..usize::from(width)).unwrap_or(&mut []);
    let (mut stats_ticks, mut push_ticks) = (0u64, 0u64);
    for y in 0..height {
        input.read_exact(frame_row)?;
        let t0 = clock.now();
        accumulator.push_row(y, frame_row);
        let t1 = clock.now();
        engine.push_row(y, frame_row);
        let t2 = clock.now();
        let (s, p) = (t1 - t0, t2 - t1);
        stats_ticks += s;
        push_ticks += p;
        // Little-endian u64: the stats ticks first, then push_row's.
        let rec = u64::from(s as u32) | u64::from(p as u32) << 32;
        output
            .write_all(&rec.to_le_bytes())
            .map_err(Failure::Output)?;
    }
    let t0 = clock.now();
    let stats = accumulator.finish();
    let t1 = clock.now();
    engine.finish(&mut features.vision, &mut features.stripe);
    let t2 = clock.now();
    let (stats_finish, finish) = (t1 - t0, t2 - t1);
    let stack = memory::stack_high_water();

    features.frame_id = 1;
    features.source = FrameSource::Injected;
    features.width = width;
    features.height = height;
    features.roi = accumulator.roi();
    features.stats = stats;
    features.threshold = threshold(&config, &stats);
    features.mode = engine.mode();
    let body = ResponseBody::<&Features, StripePageRef<'_>>::Features(features);
    let n = encode_response(&Response { id: 0, body }, tx).map_err(|_| Failure::Encode)?;
    for word in [stats_finish as u32, finish as u32, n as u32] {
        output
            .write_all(&word.to_le_bytes())
            .map_err(Failure::Output)?;
    }
    output
        .write_all(tx.get(..n).unwrap_or(&[]))
        .map_err(Failure::Output)?;
    let _ = writeln!(
        console,
        "frame: width={width} height={height} push_row_ticks={push_ticks} stats_ticks={stats_ticks} finish_ticks={finish} stats_finish_ticks={stats_finish} timer_ticks_per_{TIMER_PAIRS}={timer_ticks} stack_high_water={stack} teeth={} lines={}",
        features.vision.teeth.len(),
        features.vision.lines.len()
    );
    Ok(())
}

/// The threshold the device reports for `config` (as frames.rs `finish_frame`).
fn threshold(config: &Config, stats: &FrameStats) -> u8 {
    match config.threshold {
        ThresholdMode::Otsu => stats.otsu_threshold,
        ThresholdMode::Fixed { level } => level,
        ThresholdMode::LocalMidpoint => {
            let mid = u16::from(stats.min)
                .saturating_add(u16::from(stats.max))
                .div_ceil(2);
            u8::try_from(mid).unwrap_or(u8::MAX)
        }
    }
}

/// The configuration from its `SetConfig` request frame.
fn read_config(input: &mut semihost::File, len: usize) -> Result<Config, Failure> {
    let mut frame = [0u8; CONFIG_FRAME_MAX];
    let bytes = frame.get_mut(..len).ok_or(Failure::ConfigFrame)?;
    input.read_exact(bytes)?;
    let mut decoder = FrameDecoder::<CONFIG_FRAME_MAX>::new();
    let mut rest: &[u8] = bytes;
    while !rest.is_empty() {
        match decoder.feed(rest) {
            FeedResult::Frame { .. } => {
                return match decode_request(decoder.payload()) {
                    Ok(r) => match r.body {
                        RequestBody::SetConfig(c) => Ok(c),
                        _ => Err(Failure::ConfigFrame),
                    },
                    Err(_) => Err(Failure::ConfigFrame),
                };
            }
            FeedResult::Consumed => rest = &[],
            FeedResult::Error { rest: r, .. } => rest = r,
        }
    }
    Err(Failure::ConfigFrame)
}

/// Ticks of [`TIMER_PAIRS`] back-to-back clock reads: the stopwatch's own share of
/// each timed interval (under 1 tick a read).
fn timer_cost(clock: &clock::Clock) -> u64 {
    let mut sum = 0;
    for _ in 0..TIMER_PAIRS {
        let t0 = clock.now();
        sum += clock.now() - t0;
    }
    sum
}

fn le32(b: &[u8]) -> u32 {
    let mut w = [0u8; 4];
    w.copy_from_slice(b);
    u32::from_le_bytes(w)
}

/// `arg` with a NUL after it, in `buf`.
fn nul_terminated<'a>(arg: &[u8], buf: &'a mut [u8]) -> Result<&'a [u8], Failure> {
    let n = arg.len();
    let out = buf.get_mut(..n + 1).ok_or(Failure::Cmdline)?;
    out.get_mut(..n)
        .ok_or(Failure::Cmdline)?
        .copy_from_slice(arg);
    *out.last_mut().ok_or(Failure::Cmdline)? = 0;
    Ok(out)
}

/// Prints the location on the console and exits QEMU with status 1.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    cortex_m::interrupt::disable();
    // SAFETY: interrupts are off and `main` never runs again: the console is ours.
    let mut console = unsafe { uart::CmsdkUart::new(uart::UART1_BASE, 115_200) };
    let _ = writeln!(console, "PANIC: {info}");
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    // SAFETY: a HardFault does not return; nothing else drives the console again.
    let mut console = unsafe { uart::CmsdkUart::new(uart::UART1_BASE, 115_200) };
    let _ = writeln!(
        console,
        "HARDFAULT: pc={:#010x} lr={:#010x}",
        frame.pc(),
        frame.lr()
    );
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}
