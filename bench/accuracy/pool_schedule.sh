#!/usr/bin/env bash
# Issue 13: the difficulty-following pool schedule against the full pool on every frame, on synth
# hard seed 11 with the generated meshes and measured depth, causal, --threads 2. Prints AR (and
# the other scores) of each, the share of reduced frames, wall and CPU seconds.
#   bench/accuracy/pool_schedule.sh [path/to/grcpose] [OUT] [N ...]   (default N: 1 5 10)
set -u
G=${1:-build/src/grcpose/app/grcpose}
OUT=${2:-/tmp/grcpose-pool}
shift $(( $# < 2 ? $# : 2 ))
EVERY=${*:-1 5 10}
mkdir -p "$OUT"
D=$OUT/h11
[ -d "$D/test" ] || "$G" synth --preset hard --seed 11 --out "$D" > /dev/null
for n in $EVERY; do
  name=every$n
  /usr/bin/time -f "wall %e s, CPU %U s user" -o "$OUT/$name.time" "$G" track --dataset "$D" \
    --mesh "$D/generated/obj_{obj_id}.ply" --mesh-to-model "$D/generated/obj_{obj_id}_to_model.json" \
    --threads 2 --full-pool-every "$n" --out "$OUT/$name.csv" --diagnostics "$OUT/${name}_diag.json" \
    > /dev/null 2>> "$OUT/log.txt"
  scores=$("$G" eval --dataset "$D" --results "$OUT/$name.csv" 2>/dev/null | grep '^| all')
  share=$(python3 -c "
import json,sys
f=[f for t in json.load(open(sys.argv[1])) for f in t['frames'] if 'pool' in f]
print(f\"{sum(x['pool']=='reduced' for x in f)}/{len(f)} reduced, {sum(x['pool_fallback'] for x in f)} fallbacks\")" \
    "$OUT/${name}_diag.json")
  echo "--full-pool-every $n: $share; $(cat "$OUT/$name.time") | $scores"
done
