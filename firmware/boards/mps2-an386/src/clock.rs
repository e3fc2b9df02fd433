//! SysTick as a free-running 64-bit cycle counter, and a busy-wait `DelayNs` on it.
//!
//! SysTick counts the processor clock (CLKSOURCE = 1) down from 2^24 - 1; its
//! exception, once per wrap, extends the count to 64 bits. On the MPS2 images the
//! processor clock is 25 MHz ([`CPU_HZ`]). Under QEMU a "cycle" is virtual time:
//! without `-icount` it follows the host's wall clock; with `-icount shift=0` every
//! instruction takes 1 ns, so one tick is exactly 40 instructions (see `bench.rs`,
//! which measures this rather than assuming it). Neither is a real Cortex-M4 cycle.
//!
//! DWT CYCCNT, the usual cycle counter, is not used: QEMU does not model the DWT.

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{SCB, SYST};
use cortex_m_rt::exception;
use embedded_hal::delay::DelayNs;

/// Processor (and SysTick) clock of the MPS2 FPGA images, Hz.
pub const CPU_HZ: u32 = 25_000_000;

/// SysTick reload: the full 24-bit range, one wrap every 2^24 ticks (0.67 s).
const RELOAD: u32 = 0x00ff_ffff;

/// Wraps of SysTick since [`Clock::start`].
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// The running SysTick counter (owns SYST, so nothing else reprograms it).
pub struct Clock {
    _syst: SYST,
}

impl Clock {
    /// Starts SysTick on the processor clock with its wrap exception enabled.
    pub fn start(mut syst: SYST) -> Clock {
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        Clock { _syst: syst }
    }

    /// A delay that busy-waits on this clock.
    pub fn delay(&self) -> Delay {
        Delay { _started: () }
    }

    /// Ticks since start.
    pub fn now(&self) -> u64 {
        now()
    }

    /// The device's millisecond clock on this counter.
    pub fn millis(&self) -> Millis {
        Millis { _started: () }
    }
}

/// Milliseconds on SysTick, for the device's injection timeout.
#[derive(Clone, Copy, Debug)]
pub struct Millis {
    _started: (),
}

impl threadcam_firmware::Clock for Millis {
    fn now_ms(&mut self) -> u32 {
        // Wrapping at 2^32 ms, as the trait allows.
        (now() / u64::from(CPU_HZ / 1000)) as u32
    }
}

/// Ticks since [`Clock::start`] (only meaningful once it has been called).
pub fn now() -> u64 {
    loop {
        let before = WRAPS.load(Ordering::Acquire);
        let current = SYST::get_current() & RELOAD;
        // A wrap whose exception has not run yet (interrupts masked, or it fired
        // between the two loads): the counter has just reloaded, so it is high.
        let unhandled = SCB::is_pendst_pending() && current > RELOAD / 2;
        let after = WRAPS.load(Ordering::Acquire);
        if before == after {
            let wraps = u64::from(before) + u64::from(unhandled);
            return (wraps << 24) + u64::from(RELOAD - current);
        }
    }
}

/// `DelayNs` on SysTick (busy-wait; at least the requested time, in virtual time
/// under QEMU).
#[derive(Clone, Copy, Debug)]
pub struct Delay {
    _started: (),
}

impl DelayNs for Delay {
    fn delay_ns(&mut self, ns: u32) {
        // Ticks, rounded up: ns * 25 / 1000 at 25 MHz.
        let ticks = (u64::from(ns) * u64::from(CPU_HZ)).div_ceil(1_000_000_000);
        let start = now();
        while now().wrapping_sub(start) < ticks {}
    }
}
