/* QEMU's mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7) share this map:
   ZBT SSRAM1 (4 MiB, executable, where -kernel loads the image) at
   0x00000000 and ZBT SSRAM2/3 (4 MiB) at 0x20000000 (QEMU hw/arm/mps2.c). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
