#!/usr/bin/env bash
# Issue 14 table: refinement iterations (0/10/20 by default) vs AR, AR_MSSD, ADD-S AUC, Motion@50
# and ms/frame on synth hard seed 11, lanes metric CAD + depth, generated mesh + depth and
# metric CAD RGB only, causal and smoothed (one --all-modes pass per setting), plus framewise.
#   bench/accuracy/refine_table.sh [path/to/grcpose] [OUT] [iterations...]
# About 10 min per setting on a quiet 2-core machine. Writes OUT/table.txt.
set -u
G=${1:-build/src/grcpose/app/grcpose}
OUT=${2:-/tmp/grcpose-refine}
ITERS="${*:3}"
ITERS=${ITERS:-0 10 20}
HERE=$(cd "$(dirname "$0")" && pwd)
DS=$OUT/h11
mkdir -p "$OUT"
[ -d "$DS/test" ] || "$G" synth --preset hard --seed 11 --out "$DS" > /dev/null
lane_args() {
  case $1 in
    metric_depth) echo "" ;;
    gen_depth) echo "--mesh $DS/generated/obj_{obj_id}.ply --mesh-to-model $DS/generated/obj_{obj_id}_to_model.json" ;;
    metric_rgb) echo "--depth none" ;;
  esac
}
for lane in metric_depth gen_depth metric_rgb; do
  d=$OUT/fw; mkdir -p "$d"
  "$G" track --dataset "$DS" --scene all --out "$d/${lane}_fw.csv" --threads 2 --framewise $(lane_args $lane) > /dev/null 2>&1
  "$G" eval --dataset "$DS" --results "$d/${lane}_fw.csv" --json "$d/${lane}_fw.json" > /dev/null 2>&1
  for it in $ITERS; do
    d=$OUT/iters$it; mkdir -p "$d"
    "$G" track --dataset "$DS" --scene all --out "$d/$lane.csv" --threads 2 --all-modes \
      --diagnostics "$d/${lane}_diag.json" --refine-iters "$it" $(lane_args $lane) > /dev/null 2>&1
    for m in causal smooth; do
      "$G" eval --dataset "$DS" --results "$d/${lane}_$m.csv" --json "$d/${lane}_$m.json" > /dev/null 2>&1
    done
  done
done
args="fw:$OUT/fw"
for it in $ITERS; do args="$args iters$it:$OUT/iters$it"; done
python3 "$HERE/refine_table.py" $args | tee "$OUT/table.txt"
