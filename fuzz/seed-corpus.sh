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
printf '?+00041951m0860312+1035120d+00041852t60+00+00103' > fuzz/corpus/sokkia_reply/topcon-edm-arch-record
printf '\x06006\x03\x06006\x03?+00041951m0860312+1035120d+00041852t60+00+00103' > fuzz/corpus/sokkia_reply/topcon-exchange
for f in crates/tsloc-station/descriptions/*.toml; do cp "$f" fuzz/corpus/sokkia_reply/; done
mkdir -p fuzz/corpus/{rtde_reply,rtde_request,primary,solve_json,plan_json}
for f in fixtures/real/ur/rtde-reply-*.bin fixtures/real/ur/rtde-data-*.bin; do cp "$f" fuzz/corpus/rtde_reply/; done
for f in fixtures/real/ur/rtde-request-*.bin; do cp "$f" fuzz/corpus/rtde_request/; done
head -c 2048 fixtures/ur-sim-rtde-controller.bin > fuzz/corpus/rtde_reply/ur-sim-session
cp fixtures/ur-sim-rtde-client.bin fuzz/corpus/rtde_request/ur-sim-session
cp fixtures/real/ur/ursim58-ur5e-primary-robot-state.bin fuzz/corpus/primary/
head -c 2048 fixtures/ur-sim-primary-controller.bin > fuzz/corpus/primary/ur-sim-session
for f in examples/solve/*; do cp "$f" fuzz/corpus/solve_json/; done
for f in examples/plan/*.json; do cp "$f" fuzz/corpus/plan_json/; done
mkdir -p fuzz/corpus/abb
cp fixtures/abb/egm-robot.bin fixtures/abb/egm-sensor.bin fuzz/corpus/abb/
printf '%s' '{"_embedded":{"_state":[{"_type":"ms-robtargets","_title":"ROB_1","x":"515","y":"0","z":"712","q1":"0.7071068","q2":"0","q3":"0.7071068","q4":"0","cf1":"0","cf4":"0","cf6":"0","cfx":"0"}]}}' > fuzz/corpus/abb/rws1-robtarget
printf '%s' '{"_links":{},"state":[{"_type":"pnl-ctrlstate","_title":"ctrl-state","ctrlstate":"motoron"}]}' > fuzz/corpus/abb/rws2-ctrlstate
printf '%s' '{"_embedded":{"_state":[{"_type":"elog-message-li","_title":"/rw/elog/0/42","msgtype":"3","code":"50204","tstamp":"2026-12-18 T  10:00:00","title":"Motion supervision","desc":"","argc":"0"}]}}' > fuzz/corpus/abb/rws1-elog
printf 'HTTP/1.1 401 Unauthorized\r\nWWW-Authenticate: Digest realm="validusers@robapi.abb", nonce="n1", qop="auth", opaque="o"\r\nContent-Length: 0\r\n\r\n' > fuzz/corpus/abb/http-401
printf 'HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n3\r\nabc\r\n0\r\n\r\n' > fuzz/corpus/abb/http-chunked
printf 'POST /rw/rapid/symbol/data/RAPID/T_ROB1/TslocServer/tsloc_request?action=set&json=1 HTTP/1.1\r\nHost: x\r\nContent-Length: 7\r\n\r\nvalue=1' > fuzz/corpus/abb/http-request
printf '%s' '[[700.000,100.000,700.000],[0,1,0,0],[0,0,0,0],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]]' > fuzz/corpus/abb/rapid-robtarget
