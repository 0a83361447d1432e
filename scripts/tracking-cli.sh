#!/usr/bin/env bash
# `tsloc localize` stop and go against `tsloc localize --tracking`, on `tsloc sim site` at real
# device speeds (the host's clock and the devices' at one pace), one simulated site per seed:
# the wall-clock of each, its gate, and its error at the task's first target against the
# site's truth (horizontal, mm) with its reported 1σ there. ROBOT=abb runs the ABB arm of the
# same site (RWS 1.0, its pose streamed over EGM) instead of the UR one. SIM_ARGS are added to
# `tsloc sim site`'s (e.g. "--station-angle-lag-ms 15"), LOCALIZE_EXTRA lines to the site
# file's [localize] section (e.g. "angle_lag_sigma_ms = 20"), TOLERANCE_MM replaces the task's
# tolerance (e.g. 3.5: a failed gate's second round); MODES picks the runs; JOURNALS, a folder,
# keeps each run's journal there.
#   [ROBOT=ur|abb] [SIM_ARGS=...] [LOCALIZE_EXTRA=...] [TOLERANCE_MM=...] [MODES="static tracking"] \
#     bash scripts/tracking-cli.sh [FIRST_SEED [LAST_SEED]]
set -euo pipefail
cd "$(dirname "$0")/.."
first=${1:-1}
last=${2:-$first}
robot=${ROBOT:-ur}
read -r -a sim_args <<<"${SIM_ARGS:-}"
modes=${MODES:-static tracking}
case "$robot" in
  ur) example=examples/localize/paper-site-sim.toml ;;
  abb)
    example=examples/localize/paper-site-sim-abb.toml
    egm_port=$(python3 -c 'import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    ;;
  *) echo "ROBOT must be ur or abb" >&2; exit 2 ;;
esac
cargo build --quiet --release -p tsloc-cli
bin=target/release/tsloc
dir=$(mktemp -d)
sim=
trap 'kill "$sim" 2>/dev/null || true; rm -rf "$dir"' EXIT
for seed in $(seq "$first" "$last"); do
  rm -f "$dir/control" "$dir/sim.out"
  mkfifo "$dir/control"
  robot_args=(--rtde-port 0 --primary-port 0)
  [ "$robot" = abb ] && robot_args=(--robot abb --rws-port 0 --egm-to "127.0.0.1:$egm_port")
  "$bin" sim site --seed "$seed" "${robot_args[@]}" ${sim_args[@]+"${sim_args[@]}"} --json --link "$dir/station" \
    <"$dir/control" >"$dir/sim.out" 2>&1 &
  sim=$!
  exec 3>"$dir/control"
  for _ in $(seq 100); do [ "$(wc -l <"$dir/sim.out")" -ge 2 ] && break; sleep 0.1; done
  ready=$(sed -n 2p "$dir/sim.out")
  if [ "$robot" = abb ]; then
    url=$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["listening"]["rws"])' "$ready")
    devices=(--robot-host "$url")
  else
    rtde=$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["listening"]["rtde"].rsplit(":",1)[1])' "$ready")
    primary=$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["listening"]["primary"].rsplit(":",1)[1])' "$ready")
    devices=(--rtde-port "$rtde" --primary-port "$primary")
  fi
  # The site file with this site's rough setup, as `status` prints it.
  python3 - "$ready" "$example" "${egm_port:-}" "${LOCALIZE_EXTRA:-}" "${TOLERANCE_MM:-}" >"$dir/site.toml" <<'PY'
import json, sys
rough = json.loads(sys.argv[1])["status"]["site_file"]
for line in open(sys.argv[2]):
    if line.startswith("[localize]") and sys.argv[4]:
        line += sys.argv[4] + "\n"
    if line.startswith("tolerance_mm") and sys.argv[5]:
        line = f"tolerance_mm = {sys.argv[5]}\n"
    if line.startswith("# egm_port") and sys.argv[3]:
        line = f"egm_port = {sys.argv[3]}\n"
    elif line.startswith("position_in_base"):
        line = f"position_in_base = {rough['position_in_base']}\n"
    elif line.startswith("base_x_hz_deg"):
        line = f"base_x_hz_deg = {rough['base_x_hz_deg']}\n"
    sys.stdout.write(line)
PY
  for mode in $modes; do
    flag=()
    [ "$mode" = tracking ] && flag=(--tracking)
    start=$(date +%s.%N)
    status=0
    "$bin" localize --config "$dir/site.toml" --journal "$dir/$mode-$seed.jsonl" \
      --station-port "$dir/station" "${devices[@]}" --json \
      "${flag[@]}" >"$dir/$mode.json" 2>/dev/null || status=$?
    end=$(date +%s.%N)
    python3 - "$seed" "$mode" "$start" "$end" "$status" "$dir/$mode.json" "$ready" <<'PY'
import json, math, sys
seed, mode, start, end, status, result, ready = sys.argv[1:]
r = json.load(open(result))
truth = json.loads(ready)["status"]["truth_station_from_base"]

def rot(rpy):
    (a, b, c) = rpy  # R = Rz(yaw) Ry(pitch) Rx(roll)
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    return [[cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa],
            [sc * cb, sc * sb * sa + cc * ca, sc * sb * ca - cc * sa],
            [-sb, cb * sa, cb * ca]]

def at(pose, q):
    R = rot(pose["rotation_rpy_rad"])
    t = pose["translation_m"]
    return [sum(R[i][j] * q[j] for j in range(3)) + t[i] for i in range(3)]

if "targets" not in r:
    print(f"seed {seed:>2} {mode:>8}: {float(end) - float(start):5.1f} s wall-clock, exit {status}: {json.dumps(r)[:300]}")
    sys.exit(0)
target = r["targets"][0]
q = target["base_m"]
est, tru = at(r["pose_station_from_base"], q), at(truth, q)
error = math.hypot(est[0] - tru[0], est[1] - tru[1]) * 1e3
extra = ""
if r.get("tracking"):
    t = r["tracking"]
    extra = f", {t['samples']} samples, {len(t['gaps'])} gap(s), {t['lock_losses']} lock loss(es), time offset {t['time_offset_ms']:.2f} ± {t['time_offset_sigma_ms']:.2f} ms"
    if t.get("planned"):
        extra += f", planned {t['planned']['rms_horizontal_sigma_mm']:.2f} mm RMS at the targets, {t['planned']['duration_s']:.1f} s of motion"
    if t.get("angle_lag_ms"):
        extra += f", angle lag {t['angle_lag_ms'][0]:.2f} ± {t['angle_lag_ms'][1]:.2f} ms"
rounds = f", {r['rounds']} rounds" if r.get("rounds", 1) > 1 else ""
if r.get("tracking", {}).get("sweeps", 1) > 1:
    rounds += f" ({r['tracking']['sweeps']} sweeps fitted)"
print(f"seed {seed:>2} {mode:>8}: {float(end) - float(start):5.1f} s wall-clock, exit {status}, "
      f"{r['points']} points{rounds}, gate {'passed' if r['gate']['passed'] else 'FAILED'}; error at "
      f"target 0 {error:5.1f} mm (reported 1σ {target['horizontal_sigma_mm']:.1f} mm){extra}")
PY
  done
  [ -n "${JOURNALS:-}" ] && cp "$dir"/*-"$seed".jsonl "$JOURNALS"/
  exec 3>&-
  kill "$sim" 2>/dev/null || true
  wait "$sim" 2>/dev/null || true
done
