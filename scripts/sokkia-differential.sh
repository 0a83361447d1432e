#!/usr/bin/env bash
# The Sokkia SET description against the coded driver it replaced (commit 7ce31e6), on the same
# bytes: the two recorded traces in fixtures/, then every reply of the fuzz corpus and 40 000
# seeded mutations of two replies through both parsers (parse_set_reply), compared line by line.
# Prints the counts docs/stations.md states. Run from the repository root; builds both crates in
# a temporary directory (a few minutes on two cores).
set -euo pipefail
root=$(pwd)
work=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$work/old" 2>/dev/null || true; rm -rf "$work"' EXIT
git worktree add -q "$work/old" 7ce31e6
mkdir -p "$work/check/src"
cat > "$work/check/src/main.rs" <<'RS'
use tsloc_station::TotalStation;
use tsloc_station::host::{Replay, parse_trace};
fn main() {
    let root = std::env::args().nth(1).unwrap();
    for name in ["sokkia-pty-measure-checksum-on.trace", "sokkia-pty-measure-checksum-off.trace"] {
        let records = parse_trace(&std::fs::read_to_string(format!("{root}/fixtures/{name}")).unwrap()).unwrap();
        let o = tsloc_station::sokkia::SokkiaSet::new(Replay::new(records, 7), 10_000).measure().unwrap();
        println!("trace\t{name}\t{:#x} {:#x} {:?}", o.hz.to_bits(), o.v.to_bits(), o.sd.map(f64::to_bits));
    }
    let mut inputs: Vec<Vec<u8>> = Vec::new();
    for entry in std::fs::read_dir(format!("{root}/fuzz/corpus/sokkia_reply")).unwrap() {
        inputs.push(std::fs::read(entry.unwrap().path()).unwrap());
    }
    inputs.sort();
    let mut x: u64 = 0x9E3779B97F4A7C15;
    let mut next = || { x ^= x << 13; x ^= x >> 7; x ^= x << 17; x };
    let alphabet = b"0123456789 E+-.\r\n\x11abcdef";
    for seed in [b"0002624 0941455 0244103 88".to_vec(), b"0007476 0935020 0594426".to_vec()] {
        for _ in 0..20000 {
            let mut v = seed.clone();
            for _ in 0..(next() % 3 + 1) {
                let i = (next() as usize) % v.len();
                match next() % 3 {
                    0 => v[i] = alphabet[(next() as usize) % alphabet.len()],
                    1 => { v.remove(i); if v.is_empty() { v.push(b'0'); } }
                    _ => v.insert(i, alphabet[(next() as usize) % alphabet.len()]),
                }
            }
            inputs.push(v);
        }
    }
    for input in &inputs {
        let line = input.strip_suffix(b"\r\n").unwrap_or(input);
        match tsloc_station::sokkia::parse_set_reply(line) {
            Ok(o) => println!("{:?}\tok {:#x} {:#x} {:?}", String::from_utf8_lossy(line), o.hz.to_bits(), o.v.to_bits(), o.sd.map(f64::to_bits)),
            Err(_) => println!("{:?}\terr", String::from_utf8_lossy(line)),
        }
    }
}
RS
for side in old new; do
  crate="$work/old/crates/tsloc-station"; [ "$side" = new ] && crate="$root/crates/tsloc-station"
  printf '[package]\nname = "check"\nversion = "0.0.0"\nedition = "2024"\n[workspace]\n[dependencies]\ntsloc-station = { path = "%s", features = ["std"] }\n' "$crate" > "$work/check/Cargo.toml"
  (cd "$work/check" && CARGO_TARGET_DIR="$work/target-$side" cargo run -q --offline -- "$root") > "$work/$side.txt"
done
echo "traces: $(paste "$work/old.txt" "$work/new.txt" | grep -c '^trace.*' ) read; identical: $(paste "$work/old.txt" "$work/new.txt" | awk -F'\t' '$1=="trace" && $3==$6' | wc -l)"
paste "$work/old.txt" "$work/new.txt" | grep -v '^trace' | awk -F'\t' '
  { n++; o=($2 ~ /^ok/); w=($4 ~ /^ok/) }
  o { old_ok++ } o && w && $2==$4 { same++ } o && !w { refused++ } !o && w { more++ } o && w && $2!=$4 { differ++ }
  END { printf "replies: %d; coded read %d; described reads %d of them to the bit, refuses %d, reads %d differently; reads %d the coded one refused\n", n, old_ok, same, refused, differ+0, more }'
