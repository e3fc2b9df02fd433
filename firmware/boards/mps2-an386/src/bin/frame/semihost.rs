//! Host files through Arm semihosting (QEMU `-semihosting-config enable=on`): the
//! harness's only way in and out besides the console. Each call is one `bkpt 0xab`
//! trap that QEMU serves on the host; under `-icount` it costs the guest a handful of
//! instructions (the call and its argument block), never part of a timed interval.
//!
//! Operations (Arm "Semihosting for AArch32 and AArch64", version 2): `SYS_GET_CMDLINE`
//! (0x15), `SYS_OPEN` (0x01), `SYS_READ` (0x06), `SYS_WRITE` (0x05), `SYS_CLOSE` (0x02).

use cortex_m_semihosting::{nr, syscall};

/// A host file opened by [`open`].
pub struct File {
    fd: usize,
}

/// Why a semihosting call failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// The path is not NUL-terminated, or the host refused to open it.
    Open,
    /// The file ended (or the host failed) before the buffer was full.
    ShortRead,
    /// The host did not take every byte.
    Write,
    /// The command line does not fit the buffer (or the host has none).
    Cmdline,
}

/// Opens `path` (bytes, NUL-terminated) for reading (`write` false, mode "rb") or
/// writing (`write` true, mode "wb", truncated).
pub fn open(path: &[u8], write: bool) -> Result<File, Error> {
    let Some((&0, name)) = path.split_last() else {
        return Err(Error::Open);
    };
    let mode = if write {
        nr::open::W_TRUNC_BINARY
    } else {
        nr::open::R_BINARY
    };
    // SAFETY: SYS_OPEN reads `name.len()` bytes at `path` (which holds the NUL after
    // them) and writes nothing of ours.
    let fd = unsafe { syscall!(OPEN, path.as_ptr(), mode, name.len()) };
    if fd as isize == -1 {
        Err(Error::Open)
    } else {
        Ok(File { fd })
    }
}

impl File {
    /// Fills `buf` from the file.
    pub fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), Error> {
        let mut done = 0;
        while let Some(rest) = buf.get_mut(done..).filter(|r| !r.is_empty()) {
            // SAFETY: SYS_READ writes at most `rest.len()` bytes at `rest`, which we
            // own mutably; it returns the number of bytes NOT read.
            let left = unsafe { syscall!(READ, self.fd, rest.as_mut_ptr(), rest.len()) };
            let got = rest.len().checked_sub(left).ok_or(Error::ShortRead)?;
            if got == 0 {
                return Err(Error::ShortRead);
            }
            done += got;
        }
        Ok(())
    }

    /// Writes all of `bytes`.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), Error> {
        let mut done = 0;
        while let Some(rest) = bytes.get(done..).filter(|r| !r.is_empty()) {
            // SAFETY: SYS_WRITE reads `rest.len()` bytes at `rest`; it returns the
            // number of bytes NOT written.
            let left = unsafe { syscall!(WRITE, self.fd, rest.as_ptr(), rest.len()) };
            let put = rest.len().checked_sub(left).ok_or(Error::Write)?;
            if put == 0 {
                return Err(Error::Write);
            }
            done += put;
        }
        Ok(())
    }
}

impl Drop for File {
    fn drop(&mut self) {
        // SAFETY: SYS_CLOSE takes the handle only; nothing of ours is touched.
        let _ = unsafe { syscall!(CLOSE, self.fd) };
    }
}

/// The command line QEMU passes (`-semihosting-config ...,arg=A,arg=B`: "A B"), into
/// `buf`; returns its length (without the NUL QEMU adds).
pub fn cmdline(buf: &mut [u8]) -> Result<usize, Error> {
    let mut block = [buf.as_mut_ptr() as usize, buf.len()];
    // SAFETY: SYS_GET_CMDLINE writes at most `block[1]` bytes at `block[0]` (our
    // `buf`, borrowed mutably) and the length it wrote into `block[1]` (through a
    // pointer from a mutable borrow of `block`, which lives across the call).
    let status =
        unsafe { cortex_m_semihosting::syscall1(nr::GET_CMDLINE, block.as_mut_ptr() as usize) };
    if status != 0 || block[1] > buf.len() {
        return Err(Error::Cmdline);
    }
    Ok(block[1])
}
