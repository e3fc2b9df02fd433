//! The image's memory as the linker laid it out (cortex-m-rt's `link.x` symbols) and
//! the stack high-water mark (the reset handler paints the stack with
//! [`cortex_m_rt::STACK_PAINT_VALUE`], feature `paint-stack`; the lowest word no
//! longer painted is the deepest the stack has been).

use core::fmt;

unsafe extern "C" {
    static __etext: u8;
    static __srodata: u8;
    static __erodata: u8;
    static __sdata: u8;
    static __edata: u8;
    static __sbss: u8;
    static __ebss: u8;
    static __suninit: u8;
    static __euninit: u8;
    static _stack_end: u8;
    static _stack_start: u8;
    static _ram_start: u8;
    static _ram_end: u8;
}

fn addr(sym: &u8) -> usize {
    sym as *const u8 as usize
}

/// Sizes of the image's sections, bytes.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    /// Vector table and code (flash).
    pub text: usize,
    /// Constants (flash).
    pub rodata: usize,
    /// Initialised statics (RAM, and their initial values in flash).
    pub data: usize,
    /// Zeroed statics (RAM).
    pub bss: usize,
    /// Uninitialised statics (RAM).
    pub uninit: usize,
    /// All RAM of the budget (memory.x).
    pub ram: usize,
    /// What is left of the RAM for the stack.
    pub stack_region: usize,
}

impl Layout {
    /// Flash used: vector table, code, constants and the `.data` initialisers.
    pub fn flash(&self) -> usize {
        self.text + self.rodata + self.data
    }

    /// RAM taken by statics.
    pub fn static_ram(&self) -> usize {
        self.data + self.bss + self.uninit
    }
}

/// The layout of this image.
pub fn layout() -> Layout {
    // SAFETY: only the addresses of these linker symbols are taken, never their
    // (meaningless) contents.
    unsafe {
        Layout {
            // Flash starts at 0 with the vector table; .text follows it.
            text: addr(&__etext),
            rodata: addr(&__erodata) - addr(&__srodata),
            data: addr(&__edata) - addr(&__sdata),
            bss: addr(&__ebss) - addr(&__sbss),
            uninit: addr(&__euninit) - addr(&__suninit),
            ram: addr(&_ram_end) - addr(&_ram_start),
            stack_region: addr(&_stack_start) - addr(&_stack_end),
        }
    }
}

impl fmt::Display for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "text={} rodata={} data={} bss={} uninit={} flash={} static_ram={} ram={} stack_region={}",
            self.text,
            self.rodata,
            self.data,
            self.bss,
            self.uninit,
            self.flash(),
            self.static_ram(),
            self.ram,
            self.stack_region
        )
    }
}

/// Bytes of stack used so far (deepest point since reset).
pub fn stack_high_water() -> usize {
    // SAFETY: addresses of linker symbols only.
    let (bottom, top) = unsafe { (addr(&_stack_end), addr(&_stack_start)) };
    let mut p = bottom;
    while p < top {
        // SAFETY: [_stack_end, _stack_start) is RAM of this image, 4-byte aligned
        // (link.x asserts it); a volatile read of a stack word has no side effect.
        let w = unsafe { core::ptr::read_volatile(p as *const u32) };
        if w != cortex_m_rt::STACK_PAINT_VALUE {
            break;
        }
        p += 4;
    }
    top - p
}

/// Paints the free stack again (everything below the current stack pointer, less a
/// margin for this function's own frame), so that the high-water mark from here on
/// measures what runs after the call (the device), not the boot benchmarks.
#[inline(never)]
pub fn repaint_free_stack() {
    const MARGIN: usize = 256;
    let sp = cortex_m::register::msp::read() as usize;
    // SAFETY: address of a linker symbol only.
    let bottom = unsafe { addr(&_stack_end) };
    let mut p = bottom;
    while p + 4 <= sp.saturating_sub(MARGIN) {
        // SAFETY: [_stack_end, sp - MARGIN) is stack RAM below every live frame of
        // this thread (the stack grows down); an exception taken meanwhile pushes
        // its frame below `sp` and is finished before this loop goes on, so no live
        // data is overwritten. Aligned: `_stack_end` is 4-byte aligned (link.x).
        unsafe { core::ptr::write_volatile(p as *mut u32, cortex_m_rt::STACK_PAINT_VALUE) };
        p += 4;
    }
}
