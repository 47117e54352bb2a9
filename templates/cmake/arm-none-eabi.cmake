# A CMake toolchain file for bare-metal Arm Cortex-M with the GNU Arm toolchain
# (arm-none-eabi-gcc and newlib, on PATH):
#
#   cmake -S . -B build-m4 --toolchain "$(sdpgen cmake-dir)/arm-none-eabi.cmake"
#
# SDPGEN_ARM_FLAGS chooses the core (default a Cortex-M4F with its FPU); set it
# at configure time for another, e.g. -DSDPGEN_ARM_FLAGS="-mcpu=cortex-m0plus -mthumb".
# Executables link against newlib's nosys.specs stubs, so a program links
# without a board support package; a real board links its vendor's startup file
# and linker script instead (target_link_options).
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(SDPGEN_ARM_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16" CACHE STRING "Arm core flags (sdpgen's toolchain file)")

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
# The compiler checks build a library: there is no board to link a test program for.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(CMAKE_C_FLAGS_INIT "${SDPGEN_ARM_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT "${SDPGEN_ARM_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_EXE_LINKER_FLAGS_INIT "--specs=nosys.specs -Wl,--gc-sections")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
