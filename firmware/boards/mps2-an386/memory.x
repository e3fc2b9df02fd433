/* QEMU's mps2-an386 maps 4 MiB of ZBT SSRAM1 at 0x0000_0000 (code, the vector table
 * at 0) and 4 MiB of ZBT SSRAM2/3 at 0x2000_0000 (data). The target part is an
 * STM32F4-class MCU: 256 KiB of flash and 192 KiB of SRAM.
 *
 * Flash is linked into the budget: an image that breaks it does not link. RAM is
 * linked into the budget plus 64 KiB of QEMU's, for the stack only: the statics must
 * fit 168 KiB (the ASSERT below; the firmware checks the same at compile time,
 * STATIC_RAM_BUDGET), and the stack (cortex-m-rt: top of RAM, growing down, painted
 * from the end of the statics) gets the rest. A stack deeper than the budget leaves
 * is then measured (tests/tests/qemu.rs checks statics + stack <= 192 KiB) instead of
 * running into the statics, unseen by the painting (a frame larger than the painted
 * region skips over it). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K + 64K
}

ASSERT(__euninit - ORIGIN(RAM) <= 168K, "
threadcam mps2-an386: the statics (.data + .bss + .uninit) exceed 168 KiB, the RAM
budget of 192 KiB less the 24 KiB stack reserve");
