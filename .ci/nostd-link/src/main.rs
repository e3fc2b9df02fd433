//! Links the firmware's device loop and the protocol codec with no std (see Cargo.toml).
#![no_std]
#![no_main]

use core::convert::Infallible;
use threadcam_firmware::device::DevicePipeline;
use threadcam_firmware::{Board, Device, FrameSource};

struct Link;
impl embedded_io::ErrorType for Link {
    type Error = Infallible;
}
impl embedded_io::Read for Link {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        let n = buf.len().min(3);
        for b in buf.iter_mut().take(n) {
            *b = 0x5a;
        }
        Ok(n)
    }
}
impl embedded_io::ReadReady for Link {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(true)
    }
}
impl embedded_io::Write for Link {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

struct Sensor;
impl FrameSource for Sensor {
    type Error = ();
    fn size(&self) -> (u16, u16) {
        (64, 48)
    }
    fn begin_frame(&mut self) -> Result<(), ()> {
        Ok(())
    }
    fn read_row(&mut self, row: &mut [u8]) -> Result<(), ()> {
        row.fill(100);
        Ok(())
    }
}

struct Pin;
impl embedded_hal::digital::ErrorType for Pin {
    type Error = Infallible;
}
impl embedded_hal::digital::OutputPin for Pin {
    fn set_low(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}
impl embedded_hal::digital::InputPin for Pin {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        Ok(false)
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        Ok(true)
    }
}
struct Delay;
impl embedded_hal::delay::DelayNs for Delay {
    fn delay_ns(&mut self, _: u32) {}
}
struct Clock;
impl threadcam_firmware::Clock for Clock {
    fn now_ms(&mut self) -> u32 {
        0
    }
}

static mut DEVICE: Option<Device<Link, Sensor, Pin, Pin, Delay, Clock>> = None;
static mut PIPELINE: DevicePipeline = DevicePipeline::new();

#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    #[allow(static_mut_refs)]
    // SAFETY: single-threaded, the only access to DEVICE.
    let dev = unsafe {
        DEVICE.insert(Device::new(
            Board {
                link: Link,
                frames: Sensor,
                strobe: Pin,
                trigger: Pin,
                delay: Delay,
                clock: Clock,
                name: "nostd-link",
            },
            &mut PIPELINE,
        ))
    };
    loop {
        let _ = core::hint::black_box(dev.poll());
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}

/// What libc would give a hosted link: the x86_64 precompiled `core` calls these.
/// Byte loops through volatile accesses, so they are not turned back into calls to
/// themselves. (The thumbv7em build takes them from compiler_builtins instead.)
#[cfg(target_os = "linux")]
mod hosted {
    #[unsafe(no_mangle)]
    pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
        // SAFETY: the caller's contract is memcpy's.
        unsafe { memmove(dst, src, n) }
    }

    #[unsafe(no_mangle)]
    pub unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
        // SAFETY: the caller's contract is memmove's; copying backwards when the
        // destination is above the source handles overlap.
        unsafe {
            if (dst as usize) < (src as usize) {
                for i in 0..n {
                    dst.add(i).write_volatile(src.add(i).read_volatile());
                }
            } else {
                for i in (0..n).rev() {
                    dst.add(i).write_volatile(src.add(i).read_volatile());
                }
            }
        }
        dst
    }

    #[unsafe(no_mangle)]
    pub unsafe extern "C" fn memset(dst: *mut u8, c: i32, n: usize) -> *mut u8 {
        // SAFETY: the caller's contract is memset's.
        unsafe {
            for i in 0..n {
                dst.add(i).write_volatile(c as u8);
            }
        }
        dst
    }

    #[unsafe(no_mangle)]
    pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
        // SAFETY: the caller's contract is memcmp's.
        unsafe {
            for i in 0..n {
                let (x, y) = (a.add(i).read_volatile(), b.add(i).read_volatile());
                if x != y {
                    return i32::from(x) - i32::from(y);
                }
            }
        }
        0
    }

    #[unsafe(no_mangle)]
    pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
        // SAFETY: as memcmp.
        unsafe { memcmp(a, b, n) }
    }

    /// Never called with panic=abort; the precompiled `core` still names it.
    #[unsafe(no_mangle)]
    pub extern "C" fn rust_eh_personality() {}
}
