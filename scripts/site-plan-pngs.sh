#!/usr/bin/env bash
# The site plans in docs/site-plans.md, drawn by tsloc and rendered to PNG: `tsloc plan --svg`
# on examples/plan/wall-and-columns.json and on examples/plan/tracking-sweep.json (a planned
# sweep), and `tsloc localize --tracking` on `tsloc sim site`
# (its default JOURNAL.svg). The PNGs are rendered by resvg 0.47 with the system's fonts (a
# throwaway crate built here; DejaVu Sans on Debian): tsloc's own resvg is built without text.
#   bash scripts/site-plan-pngs.sh [OUT_DIR]   (default: docs)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs}
cargo build --quiet --release -p tsloc-cli
bin=$PWD/target/release/tsloc
dir=$(mktemp -d)
sim=
trap 'kill "$sim" 2>/dev/null || true; rm -rf "$dir"' EXIT
mkdir -p "$dir/render/src"
cat >"$dir/render/Cargo.toml" <<'TOML'
[package]
name = "svg-to-png"
version = "0.1.0"
edition = "2021"
[dependencies]
resvg = "0.47"
TOML
cat >"$dir/render/src/main.rs" <<'RS'
//! SVG to PNG with the system's fonts.
fn main() {
    let mut args = std::env::args().skip(1);
    let (input, output) = (args.next().expect("IN.svg"), args.next().expect("OUT.png"));
    let mut options = resvg::usvg::Options::default();
    options.fontdb_mut().load_system_fonts();
    options.fontdb_mut().set_sans_serif_family("DejaVu Sans");
    let tree = resvg::usvg::Tree::from_data(&std::fs::read(&input).expect("the SVG"), &options)
        .expect("an SVG");
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).expect("a size");
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.save_png(&output).expect("the PNG");
}
RS
CARGO_TARGET_DIR="$dir/render/target" cargo build --quiet --release \
  --manifest-path "$dir/render/Cargo.toml"
render=$dir/render/target/release/svg-to-png

"$bin" plan examples/plan/wall-and-columns.json --svg "$dir/plan.svg" >/dev/null
"$render" "$dir/plan.svg" "$out/site-plan-plan.png"
"$bin" plan examples/plan/tracking-sweep.json --svg "$dir/sweep.svg" >/dev/null
"$render" "$dir/sweep.svg" "$out/site-plan-sweep.png"

mkfifo "$dir/control"
"$bin" sim site --rtde-port 0 --primary-port 0 --json --link "$dir/station" \
  <"$dir/control" >"$dir/sim.out" 2>&1 &
sim=$!
exec 3>"$dir/control"
for _ in $(seq 100); do [ "$(wc -l <"$dir/sim.out")" -ge 2 ] && break; sleep 0.1; done
ready=$(sed -n 2p "$dir/sim.out")
port() { python3 -c 'import json,sys; print(json.loads(sys.argv[1])["listening"][sys.argv[2]].rsplit(":",1)[1])' "$ready" "$1"; }
"$bin" localize --config examples/localize/paper-site-sim.toml --tracking \
  --station-port "$dir/station" --rtde-port "$(port rtde)" --primary-port "$(port primary)" \
  --journal "$dir/tracking.jsonl" >/dev/null 2>&1
"$render" "$dir/tracking.svg" "$out/site-plan-tracking.png"
ls -l "$out/site-plan-plan.png" "$out/site-plan-sweep.png" "$out/site-plan-tracking.png"
