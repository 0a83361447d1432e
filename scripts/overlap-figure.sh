#!/usr/bin/env bash
# The overlap figure of the README: one `tsloc sim site` (default: real device speeds), the
# shipped example localised on it three times, with --overlap sequential (the baseline), turn
# and track (the default), with the wall-clock of each and where the time went (from the
# progress events).
#   bash scripts/overlap-figure.sh [TIME_SCALE]
set -euo pipefail
cd "$(dirname "$0")/.."
scale=${1:-1}
cargo build --quiet --release -p tsloc-cli
bin=target/release/tsloc
dir=$(mktemp -d)
trap 'kill "$sim" 2>/dev/null || true; rm -rf "$dir"' EXIT
mkfifo "$dir/control"
"$bin" sim site --rtde-port 0 --primary-port 0 --time-scale "$scale" --link "$dir/station" \
  <"$dir/control" >"$dir/sim.out" 2>&1 &
sim=$!
exec 3>"$dir/control"
for _ in $(seq 100); do [ "$(wc -l <"$dir/sim.out")" -ge 2 ] && break; sleep 0.1; done
ports=$(sed -n 2p "$dir/sim.out")
rtde=$(grep -o 'RTDE 127.0.0.1:[0-9]*' <<<"$ports" | cut -d: -f2)
primary=$(grep -o 'primary 127.0.0.1:[0-9]*' <<<"$ports" | cut -d: -f2)
for mode in sequential turn track; do
  start=$(date +%s.%N)
  "$bin" localize --config examples/localize/paper-site-sim.toml --journal "$dir/$mode.jsonl" \
    --station-port "$dir/station" --rtde-port "$rtde" --primary-port "$primary" --json \
    --overlap "$mode" >"$dir/$mode.json" 2>"$dir/$mode.progress"
  end=$(date +%s.%N)
  python3 - "$mode" "$start" "$end" "$dir/$mode.json" "$dir/$mode.progress" <<'PY'
import json, sys
mode, start, end, result, progress = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4], sys.argv[5]
r = json.load(open(result))
events = [json.loads(l)["progress"] for l in open(progress)]
arm = station = 0.0
last = None
for e in events:
    t = e["elapsed_s"]
    if e["event"] == "step" and e["text"].startswith("ATR") and last is not None:
        arm += t - last
        last = t
    elif e["event"] == "step" and e["text"].startswith("moving"):
        last = t
    elif e["event"] == "done" and last is not None:
        station += t - last
        last = t
first_move = next(e["elapsed_s"] for e in events if e["event"] == "step" and e["text"].startswith("moving"))
solve = events[-1]["elapsed_s"] - max(e["elapsed_s"] for e in events if e["event"] == "done")
t = r["pose_station_from_base"]["translation_m"]
print(f"{mode:>10}: {end - start:6.1f} s wall-clock, {r['points']} points, gate {'passed' if r['gate']['passed'] else 'FAILED'}; "
      f"connect {first_move:.1f} s, arm (move + settle) {arm:.1f} s, "
      f"station after the arm settled {station:.1f} s, solve and gate {solve:.2f} s; "
      f"t = [{t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}] m")
PY
done
