//! The CMSDK APB UART (ARM DDI0479C, "Cortex-M System Design Kit", section 4.3) as an
//! `embedded_io` byte stream, by polling.
//!
//! ```text
//!  offset  register   bits used here
//!  0x000   DATA       [7:0] rx on read (clears RXFULL), tx on write
//!  0x004   STATE      0 TXFULL, 1 RXFULL, 2 TXOVERRUN (w1c), 3 RXOVERRUN (w1c)
//!  0x008   CTRL       0 TX enable, 1 RX enable (interrupts stay off)
//!  0x010   BAUDDIV    >= 16; baud = PCLK / BAUDDIV
//! ```
//!
//! The receiver holds ONE byte. On hardware a byte that arrives while RXFULL is set
//! overwrites it and sets RXOVERRUN: this driver counts such overruns (the frame
//! decoder then rejects the damaged frame by its CRC and the host retries). QEMU's
//! model never overruns: it stops reading the host side (the pty) while RXFULL is set,
//! so the host is slowed down to the firmware's pace instead.

use crate::mmio::Reg;
use core::convert::Infallible;
use embedded_io::{ErrorType, Read, ReadReady, Write, WriteReady};

/// UART0 of the MPS2 FPGA images AN385/AN386 (QEMU `-serial` #1): the host link.
pub const UART0_BASE: usize = 0x4000_4000;
/// UART1 (QEMU `-serial` #2): the text console.
pub const UART1_BASE: usize = 0x4000_5000;

/// APB clock of the MPS2 FPGA images, Hz.
pub const PCLK_HZ: u32 = 25_000_000;

const DATA: usize = 0x000;
const STATE: usize = 0x004;
const CTRL: usize = 0x008;
const BAUDDIV: usize = 0x010;

const STATE_TXFULL: u32 = 1 << 0;
const STATE_RXFULL: u32 = 1 << 1;
const STATE_RXOVERRUN: u32 = 1 << 3;
const CTRL_TX_EN: u32 = 1 << 0;
const CTRL_RX_EN: u32 = 1 << 1;

/// One CMSDK APB UART, polled.
#[derive(Debug)]
pub struct CmsdkUart {
    data: Reg,
    state: Reg,
    /// Bytes lost to receiver overruns since start.
    overruns: u32,
}

impl CmsdkUart {
    /// Takes the UART at `base`, programs `baud` (8N1) and enables both directions.
    ///
    /// # Safety
    /// `base` must be one of this machine's CMSDK UARTs and nothing else may drive it
    /// while the returned value lives (the panic handler is the one exception: it
    /// takes the UARTs over when nothing else will run again).
    pub unsafe fn new(base: usize, baud: u32) -> CmsdkUart {
        // SAFETY: the caller hands us a CMSDK UART; these are its registers.
        let (data, state, ctrl, bauddiv) = unsafe {
            (
                Reg::at(base + DATA),
                Reg::at(base + STATE),
                Reg::at(base + CTRL),
                Reg::at(base + BAUDDIV),
            )
        };
        bauddiv.write((PCLK_HZ / baud.max(1)).max(16));
        ctrl.write(CTRL_TX_EN | CTRL_RX_EN);
        CmsdkUart {
            data,
            state,
            overruns: 0,
        }
    }

    /// Bytes lost to receiver overruns (always 0 under QEMU).
    pub fn overruns(&self) -> u32 {
        self.overruns
    }

    #[inline(always)]
    fn rx_full(&mut self) -> bool {
        let s = self.state.read();
        if s & STATE_RXOVERRUN != 0 {
            // Write one to clear; the byte in DATA is the newest one.
            self.state.write(STATE_RXOVERRUN);
            self.overruns = self.overruns.saturating_add(1);
        }
        s & STATE_RXFULL != 0
    }

    #[inline(always)]
    fn tx_full(&self) -> bool {
        self.state.read() & STATE_TXFULL != 0
    }

    /// Sends one byte, waiting for the transmitter.
    #[inline]
    pub fn write_byte(&mut self, b: u8) {
        while self.tx_full() {}
        self.data.write(u32::from(b));
    }
}

impl ErrorType for CmsdkUart {
    type Error = Infallible;
}

impl ReadReady for CmsdkUart {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(self.rx_full())
    }
}

impl Read for CmsdkUart {
    /// Waits for one byte, then takes whatever else has already arrived, up to
    /// `buf.len()`.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        let mut n = 0;
        for slot in buf.iter_mut() {
            if n > 0 && !self.rx_full() {
                break;
            }
            while !self.rx_full() {}
            // Bits [31:8] read as zero; the byte is [7:0].
            *slot = (self.data.read() & 0xff) as u8;
            n += 1;
        }
        Ok(n)
    }
}

impl WriteReady for CmsdkUart {
    fn write_ready(&mut self) -> Result<bool, Infallible> {
        Ok(!self.tx_full())
    }
}

impl Write for CmsdkUart {
    /// Waits until the transmitter takes the first byte, then sends as long as it
    /// takes more without waiting.
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        let mut n = 0;
        for &b in buf {
            if n > 0 && self.tx_full() {
                break;
            }
            self.write_byte(b);
            n += 1;
        }
        Ok(n)
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        while self.tx_full() {}
        Ok(())
    }
}

impl core::fmt::Write for CmsdkUart {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for b in s.bytes() {
            if b == b'\n' {
                self.write_byte(b'\r');
            }
            self.write_byte(b);
        }
        Ok(())
    }
}
