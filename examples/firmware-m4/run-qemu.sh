#!/usr/bin/env bash
# Builds the Cortex-M4F example, runs it on QEMU's mps2-an386 with semihosting, and prints one
# key=value per line: what it decoded and solved, and what that cost on the target (stack,
# flash, instructions). Fails when a figure misses its budget.
#
#   bash examples/firmware-m4/run-qemu.sh
#
# Installs what it needs when missing: the thumbv7em-none-eabihf target (rustup) and QEMU
# (Debian's qemu-system-arm).
set -euo pipefail
cd "$(dirname "$0")"

# Budgets (bytes): ML solve of 12 points, GeoCOM identify + measure, the clock mapping (32
# exchanges kept), the kinematic registration (48 samples; 15 unknowns: the pose, the time
# offset, the prism's cyclic error, the base's compliance, the angle–distance lag), text +
# rodata + data.
max_stack_solve=12288
max_stack_measure=4096
max_stack_clock=1024
max_stack_kinematic=18432
max_flash=139264

# The target and QEMU, installed when missing.
. ../../scripts/firmware-tools.sh

# Panic locations embed source paths: map the checkout and the cargo home to fixed names so that
# the flash figure does not depend on where the repository was cloned (as .cargo/config.toml,
# plus the remapping; RUSTFLAGS replaces the config's flags).
repo=$(cd ../.. && pwd)
cargo_home=${CARGO_HOME:-$HOME/.cargo}
export RUSTFLAGS="-C link-arg=-Tlink.x --remap-path-prefix=$repo=/tsloc --remap-path-prefix=$cargo_home=/cargo"
cargo build --release --quiet
elf=target/$target/release/tsloc-firmware-m4

# -icount shift=0: one nanosecond of virtual time per instruction, so the example's SysTick
# counts instructions (it calibrates itself against a loop of known length).
output=$(timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
  -semihosting-config enable=on,target=native -icount shift=0,align=off,sleep=off \
  -kernel "$elf") || { printf '%s\n' "$output"; echo "the example failed on QEMU" >&2; exit 1; }
printf '%s\n' "$output"

# What goes into flash: the vector table, code, read-only data and the initial values of data.
flash=0
while read -r size; do flash=$((flash + 16#$size)); done < <(readelf -SW "$elf" |
  sed -E 's/^ *\[ *[0-9]+\] *//' |
  awk '$1 == ".vector_table" || $1 == ".text" || $1 == ".rodata" || $1 == ".data" { print $5 }')
echo "flash_bytes=$flash"

value() { printf '%s\n' "$output" | sed -n "s/^$1=//p" | tail -1; }
status=0
check() { # name, value, budget
  if ! [[ "$2" =~ ^[0-9]+$ ]] || [ "$2" -gt "$3" ]; then
    echo "budget missed: $1=$2, at most $3" >&2
    status=1
  fi
}
[ "$(value solve_ok)" = 1 ] || { echo "the solve did not reject the blunder and only it" >&2; status=1; }
[ "$(value replay_finished)" = 1 ] || { echo "the trace was not replayed to its end" >&2; status=1; }
[ "$(value clock_ok)" = 1 ] || { echo "the clock mapping missed the device's time by 1 ms or more" >&2; status=1; }
[ "$(value kinematic_ok)" = 1 ] || { echo "the kinematic registration missed the offset or the pose" >&2; status=1; }
check stack_solve_bytes "$(value stack_solve_bytes)" "$max_stack_solve"
check stack_measure_bytes "$(value stack_measure_bytes)" "$max_stack_measure"
check stack_clock_bytes "$(value stack_clock_bytes)" "$max_stack_clock"
check stack_kinematic_bytes "$(value stack_kinematic_bytes)" "$max_stack_kinematic"
check flash_bytes "$flash" "$max_flash"
exit "$status"
