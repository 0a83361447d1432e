#!/usr/bin/env bash
# Seeds fuzz/corpus/<target>/ from fixtures/ (its real/ recordings included) and examples/ (run from the repo root).
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p fuzz/corpus/{geocom_reply,geocom_request,gsi_reader,sokkia_reply}
i=0
grep -h ' < ' fixtures/*.trace | sed 's/^[0-9.]* < //; s/\\r\\n$//' | while read -r line; do
  printf '%s\r\n' "$line" > "fuzz/corpus/geocom_reply/fixture-$((i++))"
done
grep -h ' > ' fixtures/*.trace | sed 's/^[0-9.]* > //; s/\\r\\n$//' | while read -r line; do
  printf '%s\r\n' "$line" > "fuzz/corpus/geocom_request/fixture-$((i++))"
done
for f in fixtures/real/gsi/*.gsi; do head -c 4096 "$f" > "fuzz/corpus/gsi_reader/$(basename "$f")"; done
printf '0002624 0941455 0244103 88\r\n' > fuzz/corpus/sokkia_reply/reference-known-answer
printf '?\r\n' > fuzz/corpus/sokkia_reply/gsi-online-ack
mkdir -p fuzz/corpus/{rtde_reply,rtde_request,primary,solve_json,plan_json}
for f in fixtures/real/ur/rtde-reply-*.bin fixtures/real/ur/rtde-data-*.bin; do cp "$f" fuzz/corpus/rtde_reply/; done
for f in fixtures/real/ur/rtde-request-*.bin; do cp "$f" fuzz/corpus/rtde_request/; done
head -c 2048 fixtures/ur-sim-rtde-controller.bin > fuzz/corpus/rtde_reply/ur-sim-session
cp fixtures/ur-sim-rtde-client.bin fuzz/corpus/rtde_request/ur-sim-session
cp fixtures/real/ur/ursim58-ur5e-primary-robot-state.bin fuzz/corpus/primary/
head -c 2048 fixtures/ur-sim-primary-controller.bin > fuzz/corpus/primary/ur-sim-session
for f in examples/solve/*; do cp "$f" fuzz/corpus/solve_json/; done
for f in examples/plan/*.json; do cp "$f" fuzz/corpus/plan_json/; done
