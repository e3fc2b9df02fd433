//! Files the host reads and writes (issue 18 items 11, 12, 15).
//!
//! ```text
//! input path ─► check_regular ─► open / read          (FIFOs, devices, folders refused)
//! outputs + inputs ─► refuse_overwrite                 (no output may be an input)
//! bytes ─► write_atomic: .NAME.tmp-PID-N in the same folder ─► fsync ─► rename onto NAME
//! ```
//!
//! Invariants:
//! - An input is read only if it is a regular file (after following symlinks): a FIFO
//!   would block the reader forever, a character device (`/dev/zero`) streams without
//!   end, and both report a length of 0.
//! - Every file the host writes goes through [`write_atomic`] / [`write_atomic_with`]:
//!   a reader (or a crash, or a full disk) sees either the old file whole or the new
//!   file whole, never a truncated one. A symlink named as output is resolved: its
//!   target is replaced, the link stays. An existing stream (a character device such
//!   as `/dev/stdout`, a FIFO) is written directly: there is no file to replace.
//! - An output that is the same file as an input (same device and inode, or the same
//!   canonical path) is refused before anything is written.

use std::fs::{File, Metadata};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why a file cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The path names something other than a regular file.
    #[error("{path}: not a regular file (a {kind}); give an image or data file")]
    NotRegular {
        /// The path.
        path: String,
        /// What it is: `FIFO`, `character device`, `directory`, ...
        kind: &'static str,
    },
    /// The operating system refused.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// An output would overwrite an input.
    #[error("{output}: refusing to write an output over the input {input}")]
    OutputIsInput {
        /// The output path.
        output: String,
        /// The input it is.
        input: String,
    },
    /// Two outputs name the same file: one would overwrite the other.
    #[error("{first} and {second} are the same output file")]
    DuplicateOutput {
        /// One output.
        first: String,
        /// The other.
        second: String,
    },
}

impl FileError {
    /// The error as an `io::Error` (the path left out), for error types that carry
    /// the path beside an `io::Error`.
    pub fn into_io(self) -> std::io::Error {
        match self {
            FileError::Io { source, .. } => source,
            FileError::NotRegular { kind, .. } => std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("not a regular file (a {kind})"),
            ),
            other => std::io::Error::other(other.to_string()),
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// What a non-regular file is, for the message.
fn kind_of(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "FIFO";
        }
        if t.is_char_device() {
            return "character device";
        }
        if t.is_block_device() {
            return "block device";
        }
        if t.is_socket() {
            return "socket";
        }
    }
    "special file"
}

/// The file's metadata if it is a regular file (symlinks followed), else
/// [`FileError::NotRegular`]. Does not open the file (opening a FIFO blocks).
pub fn check_regular(path: &Path) -> Result<Metadata, FileError> {
    let meta = std::fs::metadata(path).map_err(io(path))?;
    if meta.is_file() {
        Ok(meta)
    } else {
        Err(FileError::NotRegular {
            path: path.display().to_string(),
            kind: kind_of(&meta),
        })
    }
}

/// Opens a regular file for reading ([`check_regular`] first).
pub fn open_regular(path: &Path) -> Result<File, FileError> {
    check_regular(path)?;
    File::open(path).map_err(io(path))
}

/// Reads a regular file whole.
pub fn read(path: &Path) -> Result<Vec<u8>, FileError> {
    check_regular(path)?;
    std::fs::read(path).map_err(io(path))
}

/// Reads a regular file whole as UTF-8 text.
pub fn read_to_string(path: &Path) -> Result<String, FileError> {
    check_regular(path)?;
    std::fs::read_to_string(path).map_err(io(path))
}

/// A path as text, losslessly: as `display()` when it is valid UTF-8; otherwise
/// (Unix) every byte that is not part of valid UTF-8 written as `\xNN` and every
/// backslash as `\\`, so two different names never print the same (a CSV written
/// with `display()` would replace them with U+FFFD).
pub fn path_text(path: &Path) -> String {
    if let Some(s) = path.to_str() {
        return s.to_string();
    }
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let mut out = String::new();
        for chunk in path.as_os_str().as_bytes().utf8_chunks() {
            out.push_str(&chunk.valid().replace('\\', "\\\\"));
            for b in chunk.invalid() {
                out.push_str(&format!("\\x{b:02x}"));
            }
        }
        out
    }
    #[cfg(not(unix))]
    {
        path.display().to_string()
    }
}

/// Whether two paths name the same existing file (same device and inode on Unix,
/// same canonical path elsewhere). False when either does not exist.
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(ca), Ok(cb)) => ca == cb,
        _ => false,
    }
}

/// The path with its folder canonicalised (the file itself need not exist): two
/// spellings of one not-yet-written output compare equal.
fn normalised(path: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(path) {
        return c;
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match (std::fs::canonicalize(parent), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => path.to_path_buf(),
    }
}

/// Refuses outputs that are inputs, and outputs named twice. Call before writing
/// anything.
/// Linear in the number of paths (a batch of thousands of images and overlays).
pub fn refuse_overwrite(outputs: &[&Path], inputs: &[&Path]) -> Result<(), FileError> {
    use std::collections::HashMap;
    let mut by_name: HashMap<PathBuf, &Path> = HashMap::new();
    let mut by_id: HashMap<(u64, u64), &Path> = HashMap::new();
    for input in inputs {
        by_name.insert(normalised(input), input);
        if let Some(id) = file_id(input) {
            by_id.insert(id, input);
        }
    }
    let mut seen: HashMap<PathBuf, &Path> = HashMap::new();
    for out in outputs {
        let n = normalised(out);
        let hit = by_name
            .get(&n)
            .or_else(|| file_id(out).and_then(|id| by_id.get(&id)));
        if let Some(input) = hit {
            return Err(FileError::OutputIsInput {
                output: out.display().to_string(),
                input: input.display().to_string(),
            });
        }
        if let Some(first) = seen.insert(n, out) {
            return Err(FileError::DuplicateOutput {
                first: first.display().to_string(),
                second: out.display().to_string(),
            });
        }
    }
    Ok(())
}

/// Device and inode of an existing file (Unix); `None` elsewhere or when missing.
fn file_id(path: &Path) -> Option<(u64, u64)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

/// Writes `bytes` to `path` atomically (module doc).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically through `fill`, which writes the whole content to a
/// buffered temporary file in the same folder; on success the file is flushed,
/// synced and renamed into place, on failure removed (the old file stays).
pub fn write_atomic_with<F>(path: &Path, fill: F) -> Result<(), FileError>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    static SEQ: AtomicU64 = AtomicU64::new(0);
    if let Ok(m) = std::fs::metadata(path)
        && !m.is_file()
    {
        if m.is_dir() {
            return Err(FileError::NotRegular {
                path: path.display().to_string(),
                kind: kind_of(&m),
            });
        }
        // A stream (`--csv /dev/stdout`, a FIFO): nothing to replace, written as is.
        let result = (|| {
            let file = std::fs::OpenOptions::new().write(true).open(path)?;
            let mut w = BufWriter::new(file);
            fill(&mut w)?;
            w.flush()
        })();
        return result.map_err(io(path));
    }
    // Replace a symlink's target, not the link.
    let target = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).map_err(io(path))?,
        _ => path.to_path_buf(),
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| FileError::Io {
            path: path.display().to_string(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"),
        })?;
    let tmp = target.with_file_name(format!(
        ".{name}.tmp-{}-{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        let file = File::create_new(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        // Keep the old file's permissions.
        if let Ok(m) = std::fs::metadata(&target) {
            file.set_permissions(m.permissions())?;
        }
        drop(file);
        std::fs::rename(&tmp, &target)
    })();
    if let Err(source) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(FileError::Io {
            path: path.display().to_string(),
            source,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("threadcam-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn atomic_write_replaces_whole_and_leaves_no_temporary() {
        let d = dir("atomic");
        let p = d.join("out.json");
        std::fs::write(&p, "old").unwrap();
        write_atomic(&p, b"new content").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new content");
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, [std::ffi::OsString::from("out.json")]);
    }

    #[test]
    fn failed_write_keeps_the_old_file() {
        let d = dir("fail");
        let p = d.join("cal.json");
        std::fs::write(&p, "the old calibration").unwrap();
        let r = write_atomic_with(&p, |w| {
            w.write_all(&[b'x'; 4096])?;
            Err(std::io::Error::other("disk full"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "the old calibration");
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            1,
            "temporary left behind"
        );
    }

    #[test]
    fn outputs_onto_inputs_are_refused() {
        let d = dir("refuse");
        let a = d.join("a.png");
        std::fs::write(&a, "x").unwrap();
        let spelled = d.join(".").join("a.png");
        assert!(matches!(
            refuse_overwrite(&[&spelled], &[&a]),
            Err(FileError::OutputIsInput { .. })
        ));
        let new = d.join("new.png");
        assert!(refuse_overwrite(&[&new], &[&a]).is_ok());
        assert!(matches!(
            refuse_overwrite(&[&new, &d.join(".").join("new.png")], &[&a]),
            Err(FileError::DuplicateOutput { .. })
        ));
    }

    #[cfg(unix)]
    #[test]
    fn streams_are_written_directly_folders_refused() {
        assert!(write_atomic(Path::new("/dev/null"), b"x").is_ok());
        let d = dir("stream");
        assert!(matches!(
            write_atomic(&d, b"x"),
            Err(FileError::NotRegular { .. })
        ));
    }

    #[cfg(unix)]
    #[test]
    fn devices_and_folders_are_not_regular() {
        for p in ["/dev/zero", "/dev/null", "/tmp"] {
            assert!(
                matches!(
                    check_regular(Path::new(p)),
                    Err(FileError::NotRegular { .. })
                ),
                "{p}"
            );
        }
    }
}
