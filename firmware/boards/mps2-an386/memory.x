/* QEMU's mps2-an386 maps 4 MiB of ZBT SSRAM1 at 0x0000_0000 (code, the vector table
 * at 0) and 4 MiB of ZBT SSRAM2/3 at 0x2000_0000 (data). We link into the BUDGET of
 * the target part instead, an STM32F4-class MCU: 256 KiB of flash and 192 KiB of
 * SRAM. An image that breaks either budget does not link. The stack (cortex-m-rt:
 * top of RAM, growing down) gets what .data + .bss leave of the 192 KiB. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}
