//! The MPS2 FPGA IO block at 0x4002_8000: user LEDs and push buttons. LED0 stands in
//! for the backlight strobe, push button 0 for the trigger input.
//!
//! ```text
//!  offset  register  bits used here
//!  0x000   LED0      0 = LED0 (read back: current state)
//!  0x008   BUTTON    0 = push button 0 (read only; QEMU reads 0: never pressed)
//! ```

use crate::mmio::Reg;
use core::convert::Infallible;
use embedded_hal::digital::{ErrorType, InputPin, OutputPin, StatefulOutputPin};

const FPGAIO_BASE: usize = 0x4002_8000;
const LED0: usize = 0x000;
const BUTTON: usize = 0x008;

/// LED0 of the FPGA IO block as an output pin (the backlight strobe).
#[derive(Debug)]
pub struct Led0 {
    reg: Reg,
    /// Times the LED was switched on.
    pub flashes: u32,
}

impl Led0 {
    /// Takes LED0, switched off.
    ///
    /// # Safety
    /// Nothing else may write the LED0 register while the returned value lives.
    pub unsafe fn new() -> Led0 {
        // SAFETY: FPGAIO LED0 of the mps2 memory map (QEMU `mps2-fpgaio`).
        let reg = unsafe { Reg::at(FPGAIO_BASE + LED0) };
        reg.write(0);
        Led0 { reg, flashes: 0 }
    }
}

impl ErrorType for Led0 {
    type Error = Infallible;
}

impl OutputPin for Led0 {
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.reg.write(self.reg.read() & !1);
        Ok(())
    }

    fn set_high(&mut self) -> Result<(), Infallible> {
        self.reg.write(self.reg.read() | 1);
        self.flashes = self.flashes.saturating_add(1);
        Ok(())
    }
}

impl StatefulOutputPin for Led0 {
    fn is_set_high(&mut self) -> Result<bool, Infallible> {
        Ok(self.reg.read() & 1 != 0)
    }

    fn is_set_low(&mut self) -> Result<bool, Infallible> {
        Ok(self.reg.read() & 1 == 0)
    }
}

/// Push button 0 as the trigger input.
#[derive(Debug)]
pub struct Button0(Reg);

impl Button0 {
    /// Push button 0 (read only: any number of readers is fine).
    pub fn new() -> Button0 {
        // SAFETY: FPGAIO BUTTON of the mps2 memory map; reads have no side effects.
        Button0(unsafe { Reg::at(FPGAIO_BASE + BUTTON) })
    }
}

impl ErrorType for Button0 {
    type Error = Infallible;
}

impl InputPin for Button0 {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        Ok(self.0.read() & 1 != 0)
    }

    fn is_low(&mut self) -> Result<bool, Infallible> {
        Ok(self.0.read() & 1 == 0)
    }
}
