#!/usr/bin/env bash
# Builds the embassy firmware, runs it on QEMU's mps2-an386 wired to devices on the host, decodes
# its defmt frames with defmt-print and prints one key=value per line. Fails when a check or a
# budget is missed.
#
#   bash examples/firmware-uart/run-qemu.sh
#
# 1. One setup: `tsloc sim site` (time scale 10) holds the virtual station, whose pty QEMU opens
#    as UART0 (-chardev serial); the robot helper (hil-tests' firmware-robot) drives the site's
#    simulated UR and answers the firmware on UART1 (-chardev socket). The same setup is then
#    localised by the host's blocking driver (`tsloc localize --overlap turn`) on the same site.
# 2. Faults on the wire: `tsloc sim station --fault …` (a lost reply, a late one whose
#    transaction id is stale when it comes, a trickle that never ends a reply), each with its
#    checks on the firmware's outcomes and deadlines.
#
# Installs what it needs when missing: the thumbv7em-none-eabihf target (rustup), QEMU
# (Debian's qemu-system-arm) and defmt-print (crates.io).
set -euo pipefail
cd "$(dirname "$0")"
here=$PWD
repo=$(cd ../.. && pwd)

# Budgets (bytes): the stack's high-water mark over the whole setup (tasks, executor and
# interrupt handlers share it), text + rodata + data, data + bss. Instructions run (awake, not
# asleep in WFI) for the identification, the first point's fine adjustment and measurement, and
# the ML solve of the setup's points.
max_stack=32768
max_flash=262144
max_ram=65536
max_identify_instructions=400000
max_measure_instructions=600000
max_solve_instructions=8000000

# The target and QEMU, installed when missing.
. ../../scripts/firmware-tools.sh
defmt_print_version=1.2.0
if ! defmt-print --version 2>/dev/null | grep -q "$defmt_print_version"; then
  cargo install --quiet --locked defmt-print --version "$defmt_print_version" >&2
fi

# The host side, debug builds as the test suite's.
(cd "$repo" && cargo build --quiet -p tsloc-cli --bin tsloc -p hil-tests --bin firmware-robot)
tsloc=$repo/target/debug/tsloc
helper=$repo/target/debug/firmware-robot

cargo_home=${CARGO_HOME:-$HOME/.cargo}
export RUSTFLAGS="-C link-arg=-Tlink.x -C link-arg=-Tdefmt.x --remap-path-prefix=$repo=/tsloc --remap-path-prefix=$cargo_home=/cargo"
cargo build --release --quiet
elf=$here/target/$target/release/tsloc-firmware-uart

work=$(mktemp -d)
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  # Ended within 5 s, or killed.
  for _ in $(seq 1 50); do
    alive=0
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [ "$alive" -eq 0 ] && break
    sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT

# Waits up to 10 s for `file` to hold `lines` lines.
wait_lines() {
  for _ in $(seq 1 100); do
    [ "$(wc -l <"$1")" -ge "$2" ] && return 0
    sleep 0.1
  done
  echo "nothing came from $1:" >&2
  cat "$1" >&2
  return 1
}

# qemu NAME ARG [-chardev/-serial options…]: runs the firmware with ARG on its semihosting
# command line; its defmt frames go to $work/NAME.defmt, the decoded lines to $work/NAME.log.
qemu() {
  local name=$1 mode=$2
  shift 2
  local started=$SECONDS
  # -icount shift=0: one nanosecond of virtual time per instruction while the core runs;
  # sleep=on: while it sleeps in WFI, virtual time follows the host's, so the firmware's
  # deadlines hold against devices on the host.
  timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nodefaults -nic none \
    -display none -monitor none -icount shift=0,align=off,sleep=on \
    -semihosting-config enable=on,target=native,arg=tsloc-firmware-uart,arg="$mode" \
    "$@" -kernel "$elf" >"$work/$name.defmt" 2>"$work/$name.err" || {
    echo "the firmware ($mode) failed on QEMU:" >&2
    cat "$work/$name.err" >&2
    defmt-print -e "$elf" --log-format "{s}" <"$work/$name.defmt" >&2 || true
    return 1
  }
  echo "${name}_host_s=$((SECONDS - started))"
  defmt-print -e "$elf" --log-format "{s}" <"$work/$name.defmt" >"$work/$name.log"
}

value() { sed -n "s/^$2=//p" "$work/$1.log" | tail -1; }

# 1. One setup.
"$tsloc" sim site --time-scale 10 --rtde-port 0 --primary-port 0 --json \
  </dev/null >"$work/site.out" 2>"$work/site.err" &
pids+=($!)
wait_lines "$work/site.out" 2
pty=$(head -1 "$work/site.out")
read -r rtde primary truth < <(sed -n 2p "$work/site.out" | python3 -c '
import json, sys
s = json.load(sys.stdin)
t = s["status"]["truth_station_from_base"]["translation_m"]
print(s["listening"]["rtde"].rsplit(":", 1)[1], s["listening"]["primary"].rsplit(":", 1)[1],
      ",".join(map(repr, t)))')
site=$repo/examples/localize/paper-site-sim.toml
"$helper" --config "$site" --rtde-port "$rtde" --primary-port "$primary" \
  --journal "$work/firmware.journal" >"$work/helper.out" 2>"$work/helper.err" &
helper_pid=$!
pids+=("$helper_pid")
wait_lines "$work/helper.out" 1
helper_port=$(sed -n 's/^listening 127\.0\.0\.1://p' "$work/helper.out")
qemu setup setup \
  -chardev serial,id=station,path="$pty" -serial chardev:station \
  -chardev socket,id=robot,host=127.0.0.1,port="$helper_port" -serial chardev:robot
helper_status=0
wait "$helper_pid" || helper_status=$?
echo "transport=uart"
grep -E '^[a-z_0-9]+=' "$work/setup.log"
echo "defmt_lines_decoded=$(wc -l <"$work/setup.log")"

# The host's blocking driver on the same site, the instrument turning while the arm moves.
host_started=$(date +%s.%N)
"$tsloc" localize --config "$site" --station-port "$pty" --rtde-port "$rtde" \
  --primary-port "$primary" --overlap turn --journal "$work/host.journal" --json \
  </dev/null >"$work/host.json" 2>"$work/host.err" || {
  echo "tsloc localize on the same site failed:" >&2
  cat "$work/host.err" >&2
  exit 1
}
host_s=$(python3 -c "import time; print(f'{time.time() - $host_started:.1f}')")
python3 - "$work" "$truth" >"$work/poses" <<'EOF' || { echo "the poses could not be read" >&2; exit 1; }
import json, math, sys
work, truth = sys.argv[1], [float(v) for v in sys.argv[2].split(",")]
events = [json.loads(l) for l in open(f"{work}/helper.out") if l.startswith("{")]
firmware = [e for e in events if e.get("event") == "pose"][-1]["translation_m"]
host = json.loads(open(f"{work}/host.json").read().strip().splitlines()[-1])
host_t = host["pose_station_from_base"]["translation_m"]
def horizontal(t):
    return 1e3 * math.hypot(t[0] - truth[0], t[1] - truth[1])
print(f"{horizontal(firmware):.1f} {horizontal(host_t):.1f} {host['points']} "
      f"{1e3 * math.dist(firmware, host_t):.3f}")
EOF
read -r firmware_error host_error host_points firmware_vs_host <"$work/poses"
echo "pose_error_mm=$firmware_error"
echo "host_pose_error_mm=$host_error"
echo "host_points=$host_points"
echo "pose_vs_host_mm=$firmware_vs_host"
echo "setup_s=$(awk -v ms="$(value setup setup_ms)" 'BEGIN { printf "%.1f", ms / 1000 }')"
echo "host_setup_s=$host_s"
observed=$(grep -c '"record":"observed"' "$work/firmware.journal" || true)
echo "journal_observed=$observed"

# 2. Faults on the wire.
fault_run() { # name, fault
  "$tsloc" sim station --fault "$2" </dev/null >"$work/$1-station.out" 2>"$work/$1-station.err" &
  local station_pid=$!
  pids+=("$station_pid")
  wait_lines "$work/$1-station.out" 1
  qemu "$1" faults -chardev serial,id=station,path="$(head -1 "$work/$1-station.out")" \
    -serial chardev:station
  kill "$station_pid" 2>/dev/null || true
  sed -n 's/^fault_call k=\([0-9]\) call=\([A-Za-z]*\) outcome=\([a-z-]*\) ms=\([0-9]*\)$/'"$1"'_call\1=\2:\3:\4/p' \
    "$work/$1.log"
  echo "$1_drained=$(value "$1" fault_drained)"
}
fault_run lost silent-once
# Requests 1–10 are the two identifies, 11 the first measurement's first.
fault_run late late:11:4500
fault_run trickle trickle:4000

# What goes into flash and RAM, from the ELF's sections.
sections() {
  local total=0 size
  while read -r size; do total=$((total + 16#$size)); done < <(readelf -SW "$elf" |
    sed -E 's/^ *\[ *[0-9]+\] *//' | awk -v names="$1" '
      BEGIN { n = split(names, list, " "); for (i = 1; i <= n; i++) want[list[i]] = 1 }
      ($1 in want) { print $5 }')
  echo "$total"
}
flash=$(sections ".vector_table .text .rodata .data")
ram=$(sections ".data .bss .uninit")
echo "flash_bytes=$flash"
echo "ram_bytes=$ram"

status=0
fail() { echo "check failed: $*" >&2; status=1; }
budget() { # name, value, most
  if ! [[ "$2" =~ ^[0-9]+$ ]] || [ "$2" -gt "$3" ]; then fail "$1=$2, at most $3"; fi
}
# Outcome of a fault run's call K: CALL:OUTCOME:MS; its deadline checked to 50 ms.
call() { sed -n "s/^fault_call k=$2 call=\([A-Za-z]*\) outcome=\([a-z-]*\) ms=\([0-9]*\)$/\1:\2:\3/p" "$work/$1.log"; }
within() { # name, K, OUTCOME, deadline ms
  local got
  got=$(call "$1" "$2")
  local outcome=${got#*:}
  outcome=${outcome%%:*}
  local ms=${got##*:}
  [ "$outcome" = "$3" ] || fail "$1: call $2 gave $got, not $3"
  if [ -n "$4" ] && { [ "$ms" -lt "$4" ] || [ "$ms" -gt $(($4 + 50)) ]; }; then
    fail "$1: call $2 ended after $ms ms, not at its deadline of $4 ms"
  fi
}
[ "$(value setup firmware_ok)" = 1 ] || fail "the setup did not finish (firmware_ok)"
[ "$(value setup solve_ok)" = 1 ] || fail "the ML solve failed"
{ [[ "$(value setup points_measured)" =~ ^[0-9]+$ ]] && [ "$(value setup points_measured)" -ge 6 ]; } ||
  fail "fewer than 6 points measured"
[ -n "$(value setup identify_name)" ] || fail "the instrument was not identified"
[ "$helper_status" -eq 0 ] || fail "the robot helper ended with $helper_status: $(cat "$work/helper.err")"
[ "$observed" = "$(value setup points_measured)" ] || fail "the helper journalled $observed points, the firmware measured $(value setup points_measured)"
number() { [[ "$1" =~ ^[0-9]+(\.[0-9]+)?$ ]]; }
{ number "$firmware_error" && awk -v e="$firmware_error" 'BEGIN { exit !(e < 50) }'; } ||
  fail "the firmware's pose is $firmware_error mm off the truth"
# The same points of the same site through the same solver: the poses agree but for the
# station's noise on the two series of measurements.
{ number "$firmware_vs_host" && awk -v e="$firmware_vs_host" 'BEGIN { exit !(e < 2) }'; } ||
  fail "the firmware's pose is $firmware_vs_host mm from the host's"
[ "$host_points" = "$(value setup points_measured)" ] ||
  fail "the host measured $host_points points, the firmware $(value setup points_measured)"
for key in identify_name points_measured solve_ok stack_bytes; do
  grep -q "^$key=" "$work/setup.log" || fail "no $key line decoded"
done
grep -q '^point k=0 ' "$work/setup.log" || fail "no point line decoded"
grep -q '^pose_sigma_mm=' "$work/setup.log" || fail "no sigma line decoded"
within lost 1 timeout 1000
within lost 2 ok ""
within lost 3 ok ""
within late 2 ok ""
within late 3 timeout 4000
within late 4 ok ""
within late 5 ok ""
[ "$(value late fault_drained)" -ge 1 ] || fail "late: the stale reply was not drained"
within trickle 1 timeout 1000
within trickle 2 timeout 1000
for k in 3 4 5; do within trickle "$k" timeout 4000; done
budget stack_bytes "$(value setup stack_bytes)" "$max_stack"
budget identify_instructions "$(value setup identify_instructions)" "$max_identify_instructions"
budget measure_instructions "$(value setup measure_instructions)" "$max_measure_instructions"
budget solve_instructions "$(value setup solve_instructions)" "$max_solve_instructions"
budget flash_bytes "$flash" "$max_flash"
budget ram_bytes "$ram" "$max_ram"
[ "$flash" -gt 0 ] && [ "$ram" -gt 0 ] || fail "no flash or RAM sections read from the ELF"
exit "$status"
