//! The device side of the pseudo-terminal as an `embedded_io` link.
//!
//! The simulator holds the pty master; hosts open the slave path like any serial
//! port. The simulator also keeps the slave open itself, so that the master never
//! sees a hang-up between host sessions (a host may connect, disconnect and connect
//! again). Faults (see [`crate::fault`]) are applied to both directions.

use crate::fault::{FaultInjector, FaultSpec};
use serialport::{SerialPort, TTYPort};
use std::io::{self, Read, Write};
use std::path::PathBuf;
use std::time::Duration;

/// How long one `read_ready` waits for host bytes before saying "none".
pub const POLL_WAIT: Duration = Duration::from_millis(10);

/// A pseudo-terminal pair, the device on the master side.
pub struct PtyLink {
    master: TTYPort,
    /// Held open so the master never sees a hang-up; never read.
    _slave: TTYPort,
    slave_path: PathBuf,
    pending: Vec<u8>,
    pos: usize,
    rx_faults: FaultInjector,
    tx_faults: FaultInjector,
    tx_scratch: Vec<u8>,
    /// Bytes lost because nobody read the line.
    unsent: u64,
}

impl PtyLink {
    /// Opens a new pty pair with `faults` on the link.
    pub fn open(faults: FaultSpec) -> serialport::Result<Self> {
        let (mut master, slave) = TTYPort::pair()?;
        master.set_timeout(POLL_WAIT)?;
        let slave_path = slave.name().map(PathBuf::from).ok_or_else(|| {
            serialport::Error::new(serialport::ErrorKind::Unknown, "pty has no name")
        })?;
        // Different streams for the two directions, both from the one seed.
        let tx_spec = FaultSpec {
            seed: faults
                .seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(1),
            ..faults
        };
        Ok(PtyLink {
            master,
            _slave: slave,
            slave_path,
            pending: Vec::new(),
            pos: 0,
            rx_faults: FaultInjector::new(faults),
            tx_faults: FaultInjector::new(tx_spec),
            tx_scratch: Vec::new(),
            unsent: 0,
        })
    }

    /// The path a host opens (the slave side, e.g. `/dev/pts/3`).
    pub fn path(&self) -> &std::path::Path {
        &self.slave_path
    }

    /// Bytes the device sent that nobody read (lost like on an undrained UART).
    pub fn unsent(&self) -> u64 {
        self.unsent
    }

    /// Bytes dropped and flipped so far, both directions.
    pub fn fault_counts(&self) -> (u64, u64) {
        (
            self.rx_faults.dropped + self.tx_faults.dropped,
            self.rx_faults.flipped + self.tx_faults.flipped,
        )
    }
}

/// Errors of the simulated link.
#[derive(Debug, thiserror::Error)]
#[error("pty link: {0}")]
pub struct LinkError(#[from] io::Error);

impl embedded_io::Error for LinkError {
    fn kind(&self) -> embedded_io::ErrorKind {
        embedded_io::ErrorKind::Other
    }
}

impl embedded_io::ErrorType for PtyLink {
    type Error = LinkError;
}

impl embedded_io::ReadReady for PtyLink {
    /// Waits up to [`POLL_WAIT`] for host bytes.
    fn read_ready(&mut self) -> Result<bool, LinkError> {
        if self.pos < self.pending.len() {
            return Ok(true);
        }
        let mut buf = [0u8; 4096];
        match self.master.read(&mut buf) {
            Ok(n) => {
                self.pending.clear();
                self.pos = 0;
                self.rx_faults.apply(&buf[..n], &mut self.pending);
                Ok(!self.pending.is_empty())
            }
            Err(e)
                if e.kind() == io::ErrorKind::TimedOut || e.kind() == io::ErrorKind::WouldBlock =>
            {
                Ok(false)
            }
            Err(e) => Err(e.into()),
        }
    }
}

impl embedded_io::Read for PtyLink {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        while self.pos >= self.pending.len() {
            embedded_io::ReadReady::read_ready(self)?;
        }
        let avail = &self.pending[self.pos..];
        let n = avail.len().min(buf.len());
        buf[..n].copy_from_slice(&avail[..n]);
        self.pos += n;
        Ok(n)
    }
}

impl embedded_io::Write for PtyLink {
    fn write(&mut self, buf: &[u8]) -> Result<usize, LinkError> {
        self.tx_scratch.clear();
        self.tx_faults.apply(buf, &mut self.tx_scratch);
        // Like a UART without flow control: when nobody drains the line (no host
        // connected and the pty buffer full), what does not fit within one
        // POLL_WAIT is lost rather than wedging the device.
        let mut rest = &self.tx_scratch[..];
        while !rest.is_empty() {
            match self.master.write(rest) {
                Ok(0) => break,
                Ok(n) => rest = &rest[n..],
                Err(e)
                    if e.kind() == io::ErrorKind::TimedOut
                        || e.kind() == io::ErrorKind::WouldBlock =>
                {
                    self.unsent += rest.len() as u64;
                    break;
                }
                Err(e) => return Err(e.into()),
            }
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), LinkError> {
        self.master.flush().map_err(LinkError)
    }
}
