/* The Pixhawk 4's memory map as memory/pixhawk4.x describes it, with the
   flash's first 32 KiB (sector 0) left to PX4's bootloader: it starts the
   application at 0x08008000 (APP_LOAD_ADDRESS of TARGET_HW_PX4_FMU_V5 in the
   bootloader's hw_config.h; PX4-Autopilot's boards/px4/fmu-v5 script.ld
   links FLASH_AXIM at the same origin), after pointing VTOR at its vector
   table. The binary gets sectors 1-10; sector 11 holds the parameters, as
   without the bootloader (the bootloader's chip erase clears it too). */
MEMORY
{
  FLASH  : ORIGIN = 0x08008000, LENGTH = 1760K
  PARAMS : ORIGIN = 0x081C0000, LENGTH = 256K
  RAM    : ORIGIN = 0x20000000, LENGTH = 512K
}

/* The parameters' sector, for src/bin/pixhawk4.rs. */
_params_start = ORIGIN(PARAMS);
_params_end = ORIGIN(PARAMS) + LENGTH(PARAMS);
ASSERT(ORIGIN(FLASH) + LENGTH(FLASH) <= ORIGIN(PARAMS), "the binary's flash overlaps the parameters' sector");
