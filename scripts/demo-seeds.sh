#!/usr/bin/env bash
# The demo's figures over seeds 1–30 in the README: `tsloc demo --seed N --ties T` for every
# seed (three at a time: the simulated devices mostly wait), then per method the cycle-by-cycle
# RMS over the seeds of the A − B deviation and of the error against the truth, the mean and
# peak per seed, how often each method beats the paper's at cycle 5, and for the network its
# reported 1σ against its error (RMS) and the plan's prediction, and for tracking its time
# offset against the simulator's truth. DEMO_ARGS are given to every `tsloc demo` (e.g.
# DEMO_ARGS="--station-jitter-ms 20").
#   [DEMO_ARGS=…] bash scripts/demo-seeds.sh [TIES] [FIRST] [LAST]
set -euo pipefail
cd "$(dirname "$0")/.."
ties=${1:-3}
first=${2:-1}
last=${3:-30}
cargo build --quiet --release -p tsloc-cli
bin=$PWD/target/release/tsloc
# OUT=DIR keeps every seed's report there.
if [ -n "${OUT:-}" ]; then
  mkdir -p "$OUT"
  dir=$(cd "$OUT" && pwd)
else
  dir=$(mktemp -d)
  trap 'rm -rf "$dir"' EXIT
fi
seq "$first" "$last" | xargs -P 3 -I{} sh -c \
  "cd '$dir' && '$bin' demo --seed {} --ties $ties ${DEMO_ARGS:-} --json seed-{}.json --svg seed-{}.svg >/dev/null 2>seed-{}.err || { cat seed-{}.err >&2; exit 255; }"
python3 - "$dir" "$ties" "$first" "$last" <<'PY'
import json, math, sys
d, ties, first, last = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
runs = [json.load(open(f"{d}/seed-{s}.json")) for s in range(first, last + 1)]
names = [m["name"] for m in runs[0]["methods"]]
cycles = len(runs[0]["procedure_b_truth_mm"])
rms = lambda xs: math.sqrt(sum(x * x for x in xs) / len(xs))
print(f"seeds {first}-{last}, {ties} ties per pair of setups")
for key, title in [("cycles_mm", "A - B deviation"), ("truth_mm", "error against the truth")]:
    print(f"\n{title}, RMS over the seeds per cycle (mm); mean of per-seed means; mean of per-seed peaks")
    for n in names:
        series = [next(m for m in r["methods"] if m["name"] == n)[key] for r in runs]
        per_cycle = [rms([s[k] for s in series]) for k in range(cycles)]
        means = [sum(s) / len(s) for s in series]
        peaks = [max(s) for s in series]
        print(f"  {n:<14}" + "".join(f"{v:7.1f}" for v in per_cycle)
              + f"   mean {sum(means)/len(means):5.1f}  median {sorted(means)[len(means)//2]:5.1f}  peak {sum(peaks)/len(peaks):5.1f}")
paper_means = [(sum(m["cycles_mm"]) / cycles, max(m["cycles_mm"]), r["site"]["seed"])
               for r in runs for m in r["methods"] if m["name"] == "paper"]
closest = min(paper_means, key=lambda t: abs(t[0] - 30.0) / 30.0 + abs(t[1] - 70.0) / 70.0)
print(f"  seed closest to the paper's figure (mean 30 mm, peak 70 mm) for the paper's method: "
      f"{closest[2]} (mean {closest[0]:.1f}, peak {closest[1]:.1f})")
b = [r["procedure_b_truth_mm"] for r in runs]
print("  B (truth)     " + "".join(f"{rms([s[k] for s in b]):7.1f}" for k in range(cycles))
      + f"   mean {sum(sum(s) for s in b)/(len(b)*cycles):5.1f}  max {max(max(s) for s in b):5.1f}")
def c5(n, key="truth_mm"):
    return [next(m for m in r["methods"] if m["name"] == n)[key][-1] for r in runs]
for n in names[1:]:
    wins = sum(a < p for a, p in zip(c5(n), c5("paper")))
    print(f"\n{n}: smaller error against the truth than the paper's at cycle 5 in {wins} of {len(runs)} seeds; "
          f"cycle-5 RMS {rms(c5(n)):.1f} mm = {rms(c5(n))/rms(c5('paper')):.2f} x the paper's")
net = [next(m for m in r["methods"] if m["name"] == "tsloc-network") for r in runs]
err = [e for m in net for e in m["truth_mm"]]
sig = [s for m in net for s in m["sigma_mm"]]
pred = [p for r in runs for p in r["ties"]["predicted_mm"][1:]]
print(f"tsloc-network: RMS error {rms(err):.1f} mm, RMS reported horizontal 1-sigma {rms(sig):.1f} mm, "
      f"RMS predicted by the plan {rms(pred):.1f} mm (horizontal 1-sigma is the RMS of the XY error)")
print(f"  flat: cycle-5 RMS / cycle-1 RMS = {rms(c5('tsloc-network'))/rms([m['truth_mm'][0] for m in net]):.2f}")
s = [r["ties"]["sightings"] for r in runs]
print(f"  ties set per seed {sum(len(r['ties']['ties']) for r in runs)/len(runs):.1f}; sightings made {sum(x[0] for x in s)}, missed {sum(x[1] for x in s)}; "
      f"warnings {sum(len(r['warnings']) for r in runs)}")
print(f"  moves {sum(r['moves'] for r in runs)/len(runs):.0f}, station measurements {sum(r['measurements'] for r in runs)/len(runs):.0f} per run")
for n in names:
    ms = [m for r in runs for m in r["methods"] if m["name"] == n]
    device = [d for m in ms for d in (m.get("device_s") or [])]
    if device:
        print(f"{n}: device time per localisation {sum(device)/len(device):.1f} s mean "
              f"({min(device):.1f}-{max(device):.1f}); reported horizontal 1-sigma "
              f"{rms([x for m in ms for x in m['sigma_mm']]):.1f} mm RMS against an error of "
              f"{rms([x for m in ms for x in m['truth_mm']]):.1f}")
tracked = [m for r in runs for m in r["methods"] if m["name"] == "tsloc-tracking"]
offsets = [e for m in tracked for e in (m.get("time_offset_error_ms") or []) if e is not None]
if offsets:
    print(f"tsloc-tracking: time offset against the simulator's truth {rms(offsets):.2f} ms RMS, "
          f"largest {max(abs(e) for e in offsets):.2f} ms over {len(offsets)} localisations")
losses = [n for m in tracked for n in (m.get("lock_losses") or [])]
if losses:
    print(f"tsloc-tracking: {sum(losses)} lost lock(s) over the {len(tracked)} runs' sweeps "
          f"({sum(1 for n in losses if n)} cycle(s) with one)")
PY
