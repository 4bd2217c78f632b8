#!/usr/bin/env bash
# Accuracy benchmark of the first-frame-mask issue: medium seed 7 and hard seed 11, tracked with a
# mask on every frame and with the first frame's mask only (--masks-mode first), metric CAD with
# measured depth and RGB only, causal; AR / Motion@50 via `grcpose eval` and the IoU of the masks
# the tracker used against the true visible masks (mask_iou.py). Writes table.txt under OUT.
#   bench/accuracy/first_mask.sh [path/to/grcpose] [OUT]
set -u
G=${1:-build/src/grcpose/app/grcpose}
OUT=${2:-/tmp/grcpose-first-mask}
HERE=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$OUT"
M7=$OUT/m7 H11=$OUT/h11
[ -d "$M7/test" ] || "$G" synth --preset medium --seed 7 --out "$M7" > /dev/null
[ -d "$H11/test" ] || "$G" synth --preset hard --seed 11 --out "$H11" > /dev/null
for ds in m7 h11; do
  D=$OUT/$ds
  for lane in metric_depth metric_rgb; do
    depth=measured
    [ $lane = metric_rgb ] && depth=none
    for masks in every first; do
      name=${ds}_${lane}_${masks}
      # Results already in OUT are kept (delete them to rerun).
      [ -f "$OUT/$name.json" ] || "$G" track --dataset "$D" --scene all --depth $depth --masks-mode $masks --threads 2 \
        --out "$OUT/$name.csv" --masks-out "$OUT/${name}_masks" --diagnostics "$OUT/${name}_diag.json" \
        2>> "$OUT/log.txt" | tail -1 >> "$OUT/log.txt"
      [ -f "$OUT/$name.json" ] || "$G" eval --dataset "$D" --results "$OUT/$name.csv" --threads 2 --json "$OUT/$name.json" \
        > /dev/null 2>> "$OUT/log.txt"
      iou=$(python3 "$HERE/mask_iou.py" "$D" "$OUT/${name}_masks" --json "$OUT/${name}_iou.json" | tail -1)
      echo "$name $(python3 "$HERE/summary.py" "$OUT/$name.json") | $iou" >> "$OUT/table.txt"
    done
  done
done
cat "$OUT/table.txt"
