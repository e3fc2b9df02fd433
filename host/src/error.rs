//! Host errors: each says what failed and carries the details a script needs.

use std::path::PathBuf;
use threadcam_protocol::{DeviceError, FrameError, FrameSizeProblem};

/// Everything that can go wrong talking to a device.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// No such port.
    #[error("serial port {path} does not exist")]
    PortMissing {
        /// The port path.
        path: PathBuf,
    },
    /// Another program holds the port.
    #[error("serial port {path} is busy (opened by another program)")]
    PortBusy {
        /// The port path.
        path: PathBuf,
    },
    /// The path exists but is not a serial port (a regular file, a folder, `/dev/null`
    /// or another character device that is no terminal): bad input.
    #[error("{path} is not a serial port (a {kind})")]
    NotSerialPort {
        /// The path.
        path: PathBuf,
        /// What it is.
        kind: &'static str,
    },
    /// The port exists but cannot be opened or configured.
    #[error("cannot open serial port {path}: {source}")]
    PortOpen {
        /// The port path.
        path: PathBuf,
        /// Why.
        source: serialport::Error,
    },
    /// Reading or writing the port failed.
    #[error("serial I/O failed: {0}")]
    Io(#[from] std::io::Error),
    /// No valid answer within the timeout, after all retries.
    #[error("no answer to {request} after {attempts} attempts ({last})")]
    Timeout {
        /// The request.
        request: &'static str,
        /// Attempts made.
        attempts: u32,
        /// What the last attempt saw.
        last: String,
    },
    /// The device speaks another protocol version.
    #[error("device speaks protocol version {device}, this host speaks {host}")]
    ProtocolVersion {
        /// The device's version.
        device: u16,
        /// Ours.
        host: u16,
    },
    /// The device refused the request. A refusal the user can act on ends with what
    /// to do with this CLI (e.g. the `config set` flag that changes the ROI).
    #[error("{}", device_refusal(request, error))]
    Device {
        /// The request.
        request: &'static str,
        /// The device's error.
        error: DeviceError,
    },
    /// The device could not decode our frame, repeatedly.
    #[error("device could not decode {request}: {error} (code {code})", code = error.code())]
    Link {
        /// The request.
        request: &'static str,
        /// The device's frame error.
        error: FrameError,
    },
    /// A signal (SIGINT, SIGTERM, SIGHUP) interrupted an injection; the host sent
    /// `InjectAbort` so that the device is idle (see [`crate::interrupt`]).
    #[error(
        "interrupted by signal {signal} during an injection; the frame was aborted on the device (InjectAbort)"
    )]
    Interrupted {
        /// The signal number.
        signal: i32,
    },
    /// `SetConfig` failed (or its answer was lost) and the configuration read back
    /// afterwards is not the one asked for: the device holds `holds` (`None`: it
    /// could not be read back either, the device's configuration is unknown).
    #[error("{}", config_not_applied(cause, holds.as_deref()))]
    ConfigNotApplied {
        /// Why `SetConfig` failed.
        cause: Box<HostError>,
        /// What the device holds now, read back after the failure.
        holds: Option<Box<threadcam_protocol::Config>>,
        /// Why the read-back failed, if it did.
        readback: Option<Box<HostError>>,
    },
    /// The device answered with a message that does not answer the request.
    #[error("unexpected answer to {request}: {got}")]
    Unexpected {
        /// The request.
        request: &'static str,
        /// What came back.
        got: String,
    },
}

fn device_refusal(request: &str, error: &DeviceError) -> String {
    let mut text = format!("device refused {request}: {error} (code {})", error.code());
    if let DeviceError::FrameSizeInvalid {
        problem: FrameSizeProblem::RoiOutside(_),
        ..
    } = error
    {
        text.push_str(
            "; `threadcam config set --port PORT --roi full` (or --roi X,Y,WIDTH,HEIGHT) \
             changes the ROI the device holds",
        );
    }
    text
}

fn config_not_applied(cause: &HostError, holds: Option<&threadcam_protocol::Config>) -> String {
    match holds {
        Some(c) => format!(
            "configuration not applied ({cause}); the device holds {}",
            serde_json::to_string(c).unwrap_or_else(|_| format!("{c:?}"))
        ),
        None => format!(
            "configuration not applied ({cause}), and it could not be read back: the \
             device's configuration is unknown"
        ),
    }
}

impl HostError {
    /// Whether the error is the user's input (exit code 2) rather than the device or
    /// the link (exit code 3).
    pub fn is_bad_input(&self) -> bool {
        if let HostError::ConfigNotApplied { cause, .. } = self {
            return cause.is_bad_input();
        }
        matches!(
            self,
            HostError::PortMissing { .. }
                | HostError::NotSerialPort { .. }
                | HostError::Device {
                    error: DeviceError::InvalidConfig(_) | DeviceError::FrameSizeInvalid { .. },
                    ..
                }
        )
    }
}
