#!/usr/bin/env bash
# `tsloc localize` stop and go against `tsloc localize --tracking`, on `tsloc sim site` at real
# device speeds (the host's clock and the devices' at one pace), one simulated site per seed:
# the wall-clock of each, its gate, and its error at the task's first target against the
# site's truth (horizontal, mm) with its reported 1σ there.
#   bash scripts/tracking-cli.sh [FIRST_SEED [LAST_SEED]]
set -euo pipefail
cd "$(dirname "$0")/.."
first=${1:-1}
last=${2:-$first}
cargo build --quiet --release -p tsloc-cli
bin=target/release/tsloc
dir=$(mktemp -d)
sim=
trap 'kill "$sim" 2>/dev/null || true; rm -rf "$dir"' EXIT
for seed in $(seq "$first" "$last"); do
  rm -f "$dir/control" "$dir/sim.out"
  mkfifo "$dir/control"
  "$bin" sim site --seed "$seed" --rtde-port 0 --primary-port 0 --json --link "$dir/station" \
    <"$dir/control" >"$dir/sim.out" 2>&1 &
  sim=$!
  exec 3>"$dir/control"
  for _ in $(seq 100); do [ "$(wc -l <"$dir/sim.out")" -ge 2 ] && break; sleep 0.1; done
  ready=$(sed -n 2p "$dir/sim.out")
  rtde=$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["listening"]["rtde"].rsplit(":",1)[1])' "$ready")
  primary=$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["listening"]["primary"].rsplit(":",1)[1])' "$ready")
  # The site file with this site's rough setup, as `status` prints it.
  python3 - "$ready" examples/localize/paper-site-sim.toml >"$dir/site.toml" <<'PY'
import json, sys
rough = json.loads(sys.argv[1])["status"]["site_file"]
for line in open(sys.argv[2]):
    if line.startswith("position_in_base"):
        line = f"position_in_base = {rough['position_in_base']}\n"
    elif line.startswith("base_x_hz_deg"):
        line = f"base_x_hz_deg = {rough['base_x_hz_deg']}\n"
    sys.stdout.write(line)
PY
  for mode in static tracking; do
    flag=()
    [ "$mode" = tracking ] && flag=(--tracking)
    start=$(date +%s.%N)
    status=0
    "$bin" localize --config "$dir/site.toml" --journal "$dir/$mode-$seed.jsonl" \
      --station-port "$dir/station" --rtde-port "$rtde" --primary-port "$primary" --json \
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

target = r["targets"][0]
q = target["base_m"]
est, tru = at(r["pose_station_from_base"], q), at(truth, q)
error = math.hypot(est[0] - tru[0], est[1] - tru[1]) * 1e3
extra = ""
if r.get("tracking"):
    t = r["tracking"]
    extra = f", {t['samples']} samples, {len(t['gaps'])} gap(s), time offset {t['time_offset_ms']:.2f} ± {t['time_offset_sigma_ms']:.2f} ms"
print(f"seed {seed:>2} {mode:>8}: {float(end) - float(start):5.1f} s wall-clock, exit {status}, "
      f"{r['points']} points, gate {'passed' if r['gate']['passed'] else 'FAILED'}; error at "
      f"target 0 {error:5.1f} mm (reported 1σ {target['horizontal_sigma_mm']:.1f} mm){extra}")
PY
  done
  exec 3>&-
  kill "$sim" 2>/dev/null || true
  wait "$sim" 2>/dev/null || true
done
