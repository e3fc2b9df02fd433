//! The link UART with a stopwatch: how long the device takes to answer a request, in
//! SysTick ticks, from the byte that ends the request frame (its `0x00` delimiter) to
//! the flush of the answer. The host waits for each answer before it sends the next
//! request, so nothing else is counted; under QEMU the transmitter takes bytes
//! without delay (no baud-rate model), so this is decoding (COBS, CRC-32, postcard),
//! the work of the request (for an `InjectRow`: the row copy and the row
//! processing), and encoding the answer.
//!
//! It also marks, for [`crate::pipetime`], each request's delimiter (with the
//! request's length) and the first `write` of each answer.

use crate::clock;
use crate::uart::CmsdkUart;
use core::convert::Infallible;
use embedded_io::{ErrorType, Read, ReadReady, Write};

/// The link UART, timed.
#[derive(Debug)]
pub struct TimedLink {
    uart: CmsdkUart,
    /// Bytes of the request frame being received (since the last delimiter).
    frame_len: usize,
    /// The last request frame: when its delimiter was read, and its length.
    pending: Option<(u64, usize)>,
    /// Whether the answer to the last request has begun (its first `write`).
    answering: bool,
    /// The longest request frame answered so far (the first of that length): its
    /// length, bytes.
    pub largest_request_bytes: usize,
    /// The time it took to answer that request, ticks.
    pub largest_request_ticks: u64,
}

impl TimedLink {
    /// Times requests on `uart`.
    pub fn new(uart: CmsdkUart) -> TimedLink {
        TimedLink {
            uart,
            frame_len: 0,
            pending: None,
            answering: false,
            largest_request_bytes: 0,
            largest_request_ticks: 0,
        }
    }

    /// The UART.
    pub fn uart(&self) -> &CmsdkUart {
        &self.uart
    }
}

impl ErrorType for TimedLink {
    type Error = Infallible;
}

impl ReadReady for TimedLink {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        self.uart.read_ready()
    }
}

impl Read for TimedLink {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        let n = self.uart.read(buf)?;
        for &b in buf.iter().take(n) {
            if b != 0 {
                self.frame_len = self.frame_len.saturating_add(1);
            } else if self.frame_len > 0 {
                self.pending = Some((clock::now(), self.frame_len));
                crate::pipetime::request(self.frame_len);
                self.answering = false;
                self.frame_len = 0;
            }
        }
        Ok(n)
    }
}

impl Write for TimedLink {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        if !self.answering {
            self.answering = true;
            crate::pipetime::reply();
        }
        self.uart.write(buf)
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        self.uart.flush()?;
        if let Some((start, len)) = self.pending.take()
            && len > self.largest_request_bytes
        {
            self.largest_request_bytes = len;
            self.largest_request_ticks = clock::now().saturating_sub(start);
        }
        Ok(())
    }
}
