//! The board image and QEMU for the MCU-in-the-loop tests (`qemu.rs`,
//! `qemu_frame.rs`): the image built (or found), QEMU booted on it with the console
//! read line by line, and a loud `#### SKIP` when QEMU or the target is missing.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

pub const BOARD: &str = "mps2-an386";
pub const TARGET: &str = "thumbv7em-none-eabihf";

pub const BUILD_TIMEOUT: Duration = Duration::from_secs(900);
pub const BOOT_TIMEOUT: Duration = Duration::from_secs(20);

/// One QEMU at a time: the machine has two cores and each QEMU spins one.
static SERIAL: Mutex<()> = Mutex::new(());

pub fn one_at_a_time() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn skip(why: &str) {
    println!("\n#### SKIP: {why}: no MCU-in-the-loop test in this run\n");
    eprintln!("\n#### SKIP: {why}: no MCU-in-the-loop test in this run\n");
}

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

pub fn in_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

pub fn target_installed() -> bool {
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let Ok(out) = Command::new(rustc).args(["--print", "sysroot"]).output() else {
        return false;
    };
    let sysroot = String::from_utf8_lossy(&out.stdout).trim().to_string();
    Path::new(&sysroot)
        .join("lib/rustlib")
        .join(TARGET)
        .join("lib")
        .is_dir()
}

/// Where the board image is built: `$CARGO_TARGET_DIR/mps2-an386` or
/// `<workspace>/target/mps2-an386` (`.ci/run` builds it there first). A directory of
/// its own: the `cargo test` running this holds the lock of the workspace's.
pub fn board_target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"))
        .join(BOARD)
}

/// The image: `Ok(path)`, or `Err(reason)` to skip. Panics if it should build and
/// does not.
pub fn board_elf() -> Result<PathBuf, String> {
    static ELF: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    ELF.get_or_init(|| {
        if in_path("qemu-system-arm").is_none() {
            return Err("qemu-system-arm not installed (apt-get install qemu-system-arm)".into());
        }
        if let Some(elf) = std::env::var_os("THREADCAM_BOARD_ELF") {
            return Ok(PathBuf::from(elf));
        }
        if !target_installed() {
            return Err(format!(
                "target {TARGET} not installed (rustup target add {TARGET})"
            ));
        }
        let manifest = workspace_root().join("firmware/boards/mps2-an386/Cargo.toml");
        let dir = board_target_dir();
        std::fs::create_dir_all(&dir).unwrap();
        let log_path = dir.join("build.log");
        let log = std::fs::File::create(&log_path).unwrap();
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut child = Command::new(cargo)
            .args(["build", "--release", "--target", TARGET, "--manifest-path"])
            .arg(&manifest)
            .env("CARGO_TARGET_DIR", &dir)
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .expect("cargo runs");
        let status = wait_bounded(&mut child, BUILD_TIMEOUT, "building the board image");
        let log = std::fs::read_to_string(&log_path).unwrap_or_default();
        assert!(status.success(), "board image does not build:\n{log}");
        Ok(dir
            .join(TARGET)
            .join("release")
            .join("threadcam-mps2-an386"))
    })
    .clone()
}

pub fn wait_bounded(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: no result after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A QEMU running the board image; killed on drop.
pub struct Qemu {
    pub child: Child,
    pub pty: PathBuf,
    pub lines: Receiver<String>,
    /// Every console (and QEMU) line so far.
    pub console: Vec<String>,
}

fn forward(stream: impl Read + Send + 'static, prefix: &'static str, tx: Sender<String>) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines() {
            let Ok(line) = line else { break };
            if tx.send(format!("{prefix}{}", line.trim_end())).is_err() {
                break;
            }
        }
    });
}

impl Qemu {
    /// Boots the image and waits for the pty and the firmware's `ready:` line.
    pub fn boot(elf: &Path) -> Qemu {
        let mut child = Command::new("qemu-system-arm")
            .args(["-machine", BOARD, "-display", "none", "-monitor", "none"])
            .args(["-icount", "shift=0"])
            .args(["-semihosting-config", "enable=on,target=native"])
            .args(["-serial", "pty", "-serial", "stdio", "-kernel"])
            .arg(elf)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("qemu-system-arm starts");
        let (tx, lines) = mpsc::channel();
        forward(child.stdout.take().unwrap(), "", tx.clone());
        forward(child.stderr.take().unwrap(), "qemu: ", tx);
        let mut q = Qemu {
            child,
            pty: PathBuf::new(),
            lines,
            console: vec![],
        };
        let redirected = q.wait_for("char device redirected", BOOT_TIMEOUT);
        // "char device redirected to /dev/pts/N (label serial0)"
        q.pty = redirected
            .split_whitespace()
            .find(|w| w.starts_with("/dev/"))
            .map(PathBuf::from)
            .unwrap_or_else(|| panic!("no pty in {redirected:?}"));
        q.wait_for("ready:", BOOT_TIMEOUT);
        q
    }

    /// The next line containing `needle` (after those already read), within `limit`.
    pub fn wait_for(&mut self, needle: &str, limit: Duration) -> String {
        let deadline = Instant::now() + limit;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.console.push(line.clone());
                    if line.contains(needle) {
                        return line;
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    panic!(
                        "no {needle:?} from QEMU within {limit:?}: {:#?}",
                        self.console
                    )
                }
                Err(RecvTimeoutError::Disconnected) => {
                    let status = self.child.try_wait();
                    panic!(
                        "QEMU ended ({status:?}) before {needle:?}: {:#?}",
                        self.console
                    )
                }
            }
        }
    }

    /// Reads what the console printed within `wait`; the last line starting with
    /// `prefix`.
    pub fn latest(&mut self, prefix: &str, wait: Duration) -> Option<String> {
        let deadline = Instant::now() + wait;
        while let Ok(line) = self
            .lines
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
        {
            self.console.push(line);
        }
        self.console
            .iter()
            .rev()
            .find(|l| l.starts_with(prefix))
            .cloned()
    }
}

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `key=value` of a console line, as a number.
pub fn field(line: &str, key: &str) -> u64 {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {key}= in {line:?}"))
}

/// Boots the image, or says why not (SKIP).
pub fn boot() -> Option<Qemu> {
    match board_elf() {
        Ok(elf) => Some(Qemu::boot(&elf)),
        Err(why) => {
            skip(&why);
            None
        }
    }
}
