//! One module per subcommand.

pub mod calibrate;
pub mod calibrate_internal;
pub mod capture;
pub mod config;
pub mod demo;
pub mod design;
pub mod gauge;
pub mod info;
pub mod map;
pub mod measure;
pub mod measure_internal;
pub mod measure_step;
pub mod stats;
pub mod tolerances;
pub mod verify;

use std::path::PathBuf;
use std::time::Duration;
use threadcam_host::{Client, ClientOptions, HostError};

/// How to reach the device; shared by every subcommand that talks to one.
#[derive(clap::Args, Clone, Debug)]
pub struct PortArgs {
    /// Serial port of the device (e.g. /dev/ttyACM0, or the path `threadcam-sim serve`
    /// prints).
    #[arg(long, short, value_name = "PATH")]
    pub port: PathBuf,
    /// Answer timeout per attempt, milliseconds.
    #[arg(long, default_value_t = 1000, value_name = "MS")]
    pub timeout_ms: u64,
    /// Resends after the first attempt on timeouts and link errors (0..=100).
    #[arg(long, default_value_t = 4, value_parser = retries_range())]
    pub retries: u32,
    /// Baud rate (ignored by pseudo-terminals and USB links).
    #[arg(long, default_value_t = 921_600)]
    pub baud: u32,
}

/// The accepted `--retries` values, 0..=[`threadcam_host::client::MAX_RETRIES`].
pub fn retries_range() -> clap::builder::RangedI64ValueParser<u32> {
    clap::value_parser!(u32).range(0..=i64::from(threadcam_host::client::MAX_RETRIES))
}

impl PortArgs {
    /// Opens the port and performs the handshake.
    pub fn connect(&self) -> Result<Client, HostError> {
        check_serial_port(&self.port)?;
        Client::connect(
            &self.port,
            ClientOptions {
                baud: self.baud,
                timeout: Duration::from_millis(self.timeout_ms),
                retries: self.retries,
                ..ClientOptions::default()
            },
        )
    }
}

/// Refuses a path that exists but cannot be a serial port (issue 18 messages: a
/// regular file or /dev/null got "Not a typewriter", exit 3): anything but a character
/// device, and on Linux a character device whose `/sys/dev/char/MAJ:MIN/subsystem` is
/// not `tty`. A missing path is left to the client (`PortMissing`).
pub fn check_serial_port(path: &std::path::Path) -> Result<(), HostError> {
    let Ok(meta) = std::fs::metadata(path) else {
        return Ok(());
    };
    let not = |kind| {
        Err(HostError::NotSerialPort {
            path: path.to_path_buf(),
            kind,
        })
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::{FileTypeExt, MetadataExt};
        let t = meta.file_type();
        if !t.is_char_device() {
            return not(if t.is_file() {
                "regular file"
            } else if t.is_dir() {
                "directory"
            } else if t.is_fifo() {
                "FIFO"
            } else if t.is_socket() {
                "socket"
            } else {
                "block device"
            });
        }
        // Linux: the device's subsystem (other systems: taken as a port).
        let rdev = meta.rdev();
        let (major, minor) = (
            ((rdev >> 8) & 0xfff) | ((rdev >> 32) & !0xfff),
            (rdev & 0xff) | ((rdev >> 12) & !0xff),
        );
        let sys = std::path::PathBuf::from(format!("/sys/dev/char/{major}:{minor}/subsystem"));
        if let Ok(target) = std::fs::read_link(&sys)
            && target.file_name().is_some_and(|n| n != "tty")
        {
            return not("character device that is not a terminal");
        }
        Ok(())
    }
    #[cfg(not(unix))]
    {
        if meta.is_file() || meta.is_dir() {
            return not(if meta.is_file() {
                "regular file"
            } else {
                "directory"
            });
        }
        Ok(())
    }
}

/// Writes one line to stdout. When the reader has gone away (a closed pipe) there
/// is nobody left to tell: exit 0 at once.
pub fn write_line(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout
        .write_fmt(args)
        .and_then(|()| stdout.write_all(b"\n"))
    {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("threadcam: cannot write to stdout: {e}");
        std::process::exit(1);
    }
}

/// Prints `value` as pretty JSON on stdout.
pub fn print_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    out!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}
