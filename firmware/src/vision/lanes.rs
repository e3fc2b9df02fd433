//! The Cortex-M4's byte-lane instructions (DSP extension: `UQSUB8`, `UQADD8`,
//! `USAD8`, `USADA8`, `SMLAD`) as functions, each an `asm!` on `arm` with its
//! portable model in plain Rust beside it, so that the host runs and tests the very
//! word-parallel paths the MCU runs (the edge stage's pre-scan and smoothing, the
//! packed DEDO kernels). Every `unsafe` block of the vision core is here, and
//! so is the desktop's choice of vector width ([`vectorised`]: the same loops
//! compiled for AVX2 when the CPU has it).

/// `v`, hidden from the optimiser on `arm` (an empty `asm!`: no instruction), the
/// identity elsewhere.
#[inline(always)]
pub(crate) fn opaque(v: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let mut v = v;
        // SAFETY: an empty instruction sequence: it reads and writes only `v`'s
        // register and touches no memory, stack or flags.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!("/* {0} */", inout(reg) v, options(pure, nomem, nostack, preserves_flags));
        }
        v
    }
    #[cfg(not(target_arch = "arm"))]
    {
        v
    }
}

/// Four bytes as a little-endian word (0 if `c` is not four long).
#[inline(always)]
pub(crate) fn word(c: &[u8]) -> u32 {
    <[u8; 4]>::try_from(c).map(u32::from_le_bytes).unwrap_or(0)
}

/// Per-byte saturating subtraction `a - b` of four bytes: the Cortex-M4's `UQSUB8`
/// (DSP extension) on `arm`, the same in plain Rust elsewhere (for the host tests
/// of the word paths).
#[inline(always)]
pub(crate) fn uqsub8(a: u32, b: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: UQSUB8 reads two registers and writes one; it touches no memory,
        // no stack and no flags (unlike USUB8 it leaves the GE bits alone). The
        // firmware's only ARM target is thumbv7em (Cortex-M4F), which has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "uqsub8 {out}, {a}, {b}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let (a, b) = (a.to_le_bytes(), b.to_le_bytes());
        u32::from_le_bytes([
            a[0].saturating_sub(b[0]),
            a[1].saturating_sub(b[1]),
            a[2].saturating_sub(b[2]),
            a[3].saturating_sub(b[3]),
        ])
    }
}

/// Per-byte saturating addition `a + b` of four bytes: `UQADD8` on `arm`, the same
/// in plain Rust elsewhere (see [`uqsub8`]).
#[inline(always)]
pub(crate) fn uqadd8(a: u32, b: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: as for `uqsub8`: registers only, no memory, stack or flags.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "uqadd8 {out}, {a}, {b}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let (a, b) = (a.to_le_bytes(), b.to_le_bytes());
        u32::from_le_bytes([
            a[0].saturating_add(b[0]),
            a[1].saturating_add(b[1]),
            a[2].saturating_add(b[2]),
            a[3].saturating_add(b[3]),
        ])
    }
}

/// The sum of the four bytes' absolute differences `|a - b|`: the Cortex-M4's
/// `USAD8` (DSP extension) on `arm`, the same in plain Rust elsewhere.
#[inline(always)]
pub(crate) fn usad8(a: u32, b: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: USAD8 reads two registers and writes one; no memory, no stack,
        // no flags. thumbv7em has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "usad8 {out}, {a}, {b}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        usada8(a, b, 0)
    }
}

/// `acc` plus [`usad8`]`(a, b)`: `USADA8` on `arm`.
#[inline(always)]
pub(crate) fn usada8(a: u32, b: u32, acc: u32) -> u32 {
    #[cfg(target_arch = "arm")]
    {
        let out: u32;
        // SAFETY: USADA8 reads three registers and writes one; no memory, no
        // stack, no flags. thumbv7em has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "usada8 {out}, {a}, {b}, {acc}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                acc = in(reg) acc,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let (a, b) = (a.to_le_bytes(), b.to_le_bytes());
        a.iter()
            .zip(b)
            .fold(acc, |s, (&x, y)| s.wrapping_add(u32::from(x.abs_diff(y))))
    }
}

/// `acc` plus the products of the low and of the high signed 16-bit lanes of `a`
/// and `b`: the Cortex-M4's `SMLAD` (DSP extension) on `arm`, the same in plain
/// Rust elsewhere. The DEDO sums stay far below overflow (49 cells of at most
/// 255 x 128).
#[inline(always)]
pub(crate) fn smlad(a: u32, b: u32, acc: i32) -> i32 {
    #[cfg(target_arch = "arm")]
    {
        let out: i32;
        // SAFETY: SMLAD reads three registers and writes one; it touches no memory
        // and no stack (on overflow it would set the sticky Q flag, which nothing
        // here reads; flags are declared clobbered). thumbv7em has it.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "smlad {out}, {a}, {b}, {acc}",
                out = lateout(reg) out,
                a = in(reg) a,
                b = in(reg) b,
                acc = in(reg) acc,
                options(pure, nomem, nostack)
            );
        }
        out
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let lo = i32::from(a as u16 as i16) * i32::from(b as u16 as i16);
        let hi = i32::from((a >> 16) as u16 as i16) * i32::from((b >> 16) as u16 as i16);
        acc.wrapping_add(lo).wrapping_add(hi)
    }
}

/// Whether this CPU runs AVX2 code: CPUID reports AVX2, AVX and OSXSAVE, and
/// XGETBV that the OS saves the SSE and AVX registers. Asked once (cached); `false`
/// on every target but `x86_64` (where only the host tests ask).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use core::sync::atomic::{AtomicU8, Ordering};
        // 0 not asked yet, 1 no, 2 yes.
        static AVX2: AtomicU8 = AtomicU8::new(0);
        match AVX2.load(Ordering::Relaxed) {
            1 => return false,
            2 => return true,
            _ => {}
        }
        use core::arch::x86_64::{__cpuid, __cpuid_count};
        let leaf1 = __cpuid(1).ecx;
        let (osxsave, avx) = ((leaf1 >> 27) & 1 == 1, (leaf1 >> 28) & 1 == 1);
        let avx2 = __cpuid(0).eax >= 7 && (__cpuid_count(7, 0).ebx >> 5) & 1 == 1;
        // XCR0 bits 1 and 2: the XMM and YMM state.
        let ok = osxsave && avx && avx2 && xcr0() & 0b110 == 0b110;
        AVX2.store(if ok { 2 } else { 1 }, Ordering::Relaxed);
        ok
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// XCR0, the OS's register state enable mask (only asked once CPUID reported
/// OSXSAVE).
#[cfg(target_arch = "x86_64")]
fn xcr0() -> u64 {
    #[target_feature(enable = "xsave")]
    fn read() -> u64 {
        // SAFETY: XGETBV with ECX 0 reads XCR0; it needs OSXSAVE (CR4.OSXSAVE),
        // which the caller checked in CPUID leaf 1. Registers only.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::x86_64::_xgetbv(0)
        }
    }
    // SAFETY: `read` needs the XSAVE instructions, which OSXSAVE implies.
    #[allow(unsafe_code)]
    unsafe {
        read()
    }
}

/// A loop of the desktop for [`vectorised`]. `run` must be `#[inline(always)]`
/// (and so must what it calls): it is compiled into both builds.
pub(crate) trait Kernel {
    /// What the loop returns.
    type Out;
    /// Runs the loop.
    fn run(self) -> Self::Out;
}

/// `k.run()`, compiled for AVX2 if `wide` and the CPU has it ([`avx2`]), else
/// as the target is (SSE2 on `x86_64`): the same Rust code, twice as many bytes a
/// vector step where it vectorises. Integer arithmetic, so both builds give the
/// same bits (the host tests run both).
#[inline(always)]
pub(crate) fn vectorised<K: Kernel>(wide: bool, k: K) -> K::Out {
    #[cfg(target_arch = "x86_64")]
    if wide && avx2() {
        #[target_feature(enable = "avx2")]
        fn with_avx2<K: Kernel>(k: K) -> K::Out {
            k.run()
        }
        // SAFETY: the CPU has AVX2 and the OS saves its registers (`avx2`).
        #[allow(unsafe_code)]
        return unsafe { with_avx2(k) };
    }
    let _ = wide;
    k.run()
}
