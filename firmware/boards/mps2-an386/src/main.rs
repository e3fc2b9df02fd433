#![doc = include_str!("../README.md")]
#![no_std]
#![no_main]
#![deny(unsafe_op_in_unsafe_fn)]

mod bench;
mod clock;
mod fpgaio;
mod memory;
mod mmio;
mod pipetime;
mod sensor;
mod timed;
mod uart;

use core::fmt::Write;
use core::mem::MaybeUninit;
use cortex_m_rt::{ExceptionFrame, entry, exception};
use threadcam_firmware::device::DevicePipeline;
use threadcam_firmware::{Board, Device};

/// Board name reported in `Info`.
pub const BOARD_NAME: &str = "mps2-an386";

/// Baud rate programmed into the link UART (QEMU's pty ignores it; a real CMSDK UART
/// at 25 MHz PCLK gets BAUDDIV 27, 0.5 % off).
pub const LINK_BAUD: u32 = 921_600;
/// Baud rate of the console UART.
pub const CONSOLE_BAUD: u32 = 115_200;

/// Idle polls (nothing received) after which the console report is refreshed.
const IDLE_POLLS_PER_REPORT: u32 = 20_000;

type BoardDevice = Device<
    timed::TimedLink,
    sensor::TestCard,
    fpgaio::Led0,
    fpgaio::Button0,
    clock::Delay,
    clock::Millis,
    pipetime::TimedPipeline,
>;

/// What the console reports while the device runs; printed when it changes.
#[derive(Clone, Copy, PartialEq, Eq, Default)]
struct Report {
    busiest_poll_ticks: u64,
    largest_request_bytes: usize,
    largest_request_ticks: u64,
    stack_high_water: usize,
    overruns: u32,
    flashes: u32,
}

#[entry]
fn main() -> ! {
    // The device (about 30 KiB) and its vision pipeline (about 122 KiB) live in
    // .bss, not on the stack: the pipeline's initial state is all zero bits, so it
    // needs no flash image either. cortex-m-rt turns these into `&'static mut`s that
    // only `main` (which runs once) can see.
    static mut DEVICE: MaybeUninit<BoardDevice> = MaybeUninit::uninit();
    static mut PIPELINE: DevicePipeline = DevicePipeline::new();

    let Some(cp) = cortex_m::Peripherals::take() else {
        // Cannot happen: `main` is the only taker.
        loop {
            cortex_m::asm::nop();
        }
    };
    let clock = clock::Clock::start(cp.SYST);
    // SAFETY: UART1 is the console, used by `main` only (and the panic handler).
    let mut console = unsafe { uart::CmsdkUart::new(uart::UART1_BASE, CONSOLE_BAUD) };
    let layout = memory::layout();
    let _ = writeln!(
        console,
        "threadcam {BOARD_NAME}: firmware {}.{}.{}, protocol {}",
        threadcam_firmware::FIRMWARE_VERSION.major,
        threadcam_firmware::FIRMWARE_VERSION.minor,
        threadcam_firmware::FIRMWARE_VERSION.patch,
        threadcam_protocol::PROTOCOL_VERSION
    );
    let _ = writeln!(
        console,
        "memory: {layout} device={}",
        core::mem::size_of::<BoardDevice>()
    );
    // Each stage's stack is measured on its own (painted afresh before it): the boot
    // benchmarks, the construction of the device, the device's main loop. The image
    // needs the deepest of the three.
    bench::run(&clock, &mut console);
    let bench_stack = memory::stack_high_water();
    memory::repaint_free_stack();
    let device = init_device(DEVICE, PIPELINE, &clock);
    let init_stack = memory::stack_high_water();
    memory::repaint_free_stack();
    let _ = writeln!(
        console,
        "boot stack: bench={bench_stack} init={init_stack} region={}",
        layout.stack_region
    );
    let _ = writeln!(console, "ready: host link on UART0");
    serve(device, &clock, &mut console)
}

/// The main loop: polls the device, reports on the console when idle. Not inlined:
/// the device's frame (`Device::poll` and all it inlines, about 22 KiB) is then on
/// the stack only from here on, not under the boot benchmarks.
#[inline(never)]
fn serve(device: &mut BoardDevice, clock: &clock::Clock, console: &mut uart::CmsdkUart) -> ! {
    let mut shown_times = pipetime::FrameTimes::default();
    let mut shown = Report::default();
    let mut now = Report::default();
    let mut idle: u32 = 0;
    loop {
        let t0 = clock.now();
        // The link cannot fail (`Infallible`): nothing to handle.
        let Ok(busy) = device.poll();
        if busy {
            now.busiest_poll_ticks = now.busiest_poll_ticks.max(clock.now() - t0);
            idle = 0;
            continue;
        }
        idle = idle.saturating_add(1);
        if idle == IDLE_POLLS_PER_REPORT {
            now.stack_high_water = memory::stack_high_water();
            let link = &device.board().link;
            now.overruns = link.uart().overruns();
            now.largest_request_bytes = link.largest_request_bytes;
            now.largest_request_ticks = link.largest_request_ticks;
            now.flashes = device.board().strobe.flashes;
            let times = pipetime::last_frame();
            if times != shown_times {
                shown_times = times;
                let _ = writeln!(
                    console,
                    "pipeline: frame={} rows={} row_ticks={} min_row_ticks={} max_row_ticks={} last_row_ticks={} finish_ticks={}",
                    times.frame,
                    times.rows,
                    times.row_ticks,
                    times.min_row_ticks,
                    times.max_row_ticks,
                    times.last_row_ticks,
                    times.finish_ticks
                );
            }
            if now != shown {
                shown = now;
                let _ = writeln!(
                    console,
                    "report: busiest_poll_ticks={} largest_request_bytes={} largest_request_ticks={} stack_high_water={} uart_overruns={} strobe_flashes={}",
                    now.busiest_poll_ticks,
                    now.largest_request_bytes,
                    now.largest_request_ticks,
                    now.stack_high_water,
                    now.overruns,
                    now.flashes
                );
            }
        }
    }
}

/// Builds the device in its static. Not inlined: `Device::new` returns the device
/// (about 30 KiB) by value, and that temporary is on this function's stack frame,
/// which is gone once the device runs (in `main` it would stay for good, under the
/// boot benchmarks and the main loop).
#[inline(never)]
fn init_device(
    slot: &'static mut MaybeUninit<BoardDevice>,
    pipeline: &'static mut DevicePipeline,
    clock: &clock::Clock,
) -> &'static mut BoardDevice {
    // SAFETY: UART0 is the host link, owned by the device from here on.
    let link = timed::TimedLink::new(unsafe { uart::CmsdkUart::new(uart::UART0_BASE, LINK_BAUD) });
    // SAFETY: LED0 is written by the device's strobe only.
    let strobe = unsafe { fpgaio::Led0::new() };
    slot.write(Device::new(
        Board {
            link,
            frames: sensor::TestCard::default(),
            strobe,
            trigger: fpgaio::Button0::new(),
            delay: clock.delay(),
            clock: clock.millis(),
            name: BOARD_NAME,
        },
        pipetime::TimedPipeline::new(pipeline),
    ))
}

/// Prints the location on the console (UART1) and, framed by zero bytes so the host's
/// decoder drops it as one bad frame, on the link (UART0); then stops QEMU through
/// semihosting (exit status 1). Without semihosting the `bkpt` faults and the core
/// stays in the HardFault handler: halted either way.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    cortex_m::interrupt::disable();
    // SAFETY: interrupts are off and `main` never runs again: the UARTs are ours.
    let mut console = unsafe { uart::CmsdkUart::new(uart::UART1_BASE, CONSOLE_BAUD) };
    let _ = writeln!(console, "PANIC: {info}");
    // SAFETY: as above.
    let mut link = unsafe { uart::CmsdkUart::new(uart::UART0_BASE, LINK_BAUD) };
    let _ = write!(link, "\0PANIC: {info}\0");
    let _ = embedded_io::Write::flush(&mut link);
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    // SAFETY: a HardFault does not return; nothing else drives the console again.
    let mut console = unsafe { uart::CmsdkUart::new(uart::UART1_BASE, CONSOLE_BAUD) };
    let _ = writeln!(
        console,
        "HARDFAULT: pc={:#010x} lr={:#010x}",
        frame.pc(),
        frame.lr()
    );
    loop {
        cortex_m::asm::nop();
    }
}
