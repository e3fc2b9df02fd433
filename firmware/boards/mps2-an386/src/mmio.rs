//! Volatile access to a 32-bit memory-mapped register.

/// One 32-bit device register at a fixed address.
#[derive(Clone, Copy, Debug)]
pub struct Reg(usize);

impl Reg {
    /// The register at `addr`.
    ///
    /// # Safety
    /// `addr` must be a 4-byte aligned device register of this machine that may be
    /// read and written with 32-bit accesses at any time (the callers in this crate
    /// name the registers of QEMU's `mps2-an386` memory map).
    pub const unsafe fn at(addr: usize) -> Reg {
        Reg(addr)
    }

    /// Reads the register.
    #[inline(always)]
    pub fn read(self) -> u32 {
        // SAFETY: `Reg::at`'s contract: an aligned, always-accessible device register.
        unsafe { core::ptr::read_volatile(self.0 as *const u32) }
    }

    /// Writes the register.
    #[inline(always)]
    pub fn write(self, value: u32) {
        // SAFETY: `Reg::at`'s contract: an aligned, always-accessible device register.
        unsafe { core::ptr::write_volatile(self.0 as *mut u32, value) }
    }
}
