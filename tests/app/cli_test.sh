#!/usr/bin/env bash
# grcpose CLI contract: synth -> track -> eval on a tiny dataset, then bad inputs, each of which
# must exit with code 2, name the offending path or line, and leave no output file behind.
# Usage: cli_test.sh <grcpose binary> <work dir>
set -u
G=$1
W=$2
rm -rf "$W" && mkdir -p "$W"
fail() { echo "FAIL: $*" >&2; exit 1; }

# expect_error <substring> <output that must not exist> -- args...
expect_error() {
  local want=$1 out=$2
  shift 3
  local err
  err=$("$G" "$@" 2>&1 >/dev/null)
  local rc=$?
  [ $rc -eq 2 ] || fail "grcpose $*: exit code $rc, expected 2 ($err)"
  [[ "$err" == *"$want"* ]] || fail "grcpose $*: message '$err' does not mention '$want'"
  [ -z "$out" ] || [ ! -e "$out" ] || fail "grcpose $*: left $out behind"
  [[ "$err" != *"nan"* ]] || fail "grcpose $*: NaN in message"
}

D=$W/ds
"$G" synth --out "$D" --seed 3 --scenes 1 --frames 4 --width 320 --height 240 > /dev/null \
  || fail "synth failed"
"$G" track --dataset "$D" --scene 0 --out "$W/r.csv" --poses-dir "$W/poses" --threads 2 \
  > /dev/null 2>&1 || fail "track failed"
[ "$(wc -l < "$W/r.csv")" -eq 5 ] || fail "results CSV should have a header and 4 rows"
[ "$(ls "$W/poses" | wc -l)" -eq 4 ] || fail "expected 4 pose files"
grep -qi nan "$W/r.csv" && fail "NaN in the results CSV"
"$G" eval --dataset "$D" --results "$W/r.csv" --json "$W/e.json" > /dev/null 2>&1 \
  || fail "eval failed"
grep -q '"ar"' "$W/e.json" || fail "eval JSON has no AR"

# Ground truth as results scores AR = 1 (the evaluator and the writers agree end to end).
python3 - "$D" "$W/gt.csv" <<'PY' || fail "could not write the GT CSV"
import json, sys
d, out = sys.argv[1], sys.argv[2]
gt = json.load(open(f"{d}/test/000000/scene_gt.json"))
with open(out, "w") as f:
    f.write("scene_id,im_id,obj_id,score,R,t,time\n")
    for im, insts in sorted(gt.items(), key=lambda kv: int(kv[0])):
        for g in insts:
            f.write(f"0,{im},{g['obj_id']},1,{' '.join(map(str, g['cam_R_m2c']))},"
                    f"{' '.join(map(str, g['cam_t_m2c']))},0.1\n")
PY
"$G" eval --dataset "$D" --results "$W/gt.csv" --json "$W/gt.json" > /dev/null 2>&1 || fail "eval gt"
python3 -c "import json,sys; s=json.load(open(sys.argv[1]))['scores']; sys.exit(0 if abs(s['ar']-1)<1e-12 else 1)" \
  "$W/gt.json" || fail "GT as results does not give AR = 1"

# Bad inputs.
expect_error "not_there" "$W/x.csv" -- track --dataset "$W/not_there" --scene 0 --out "$W/x.csv"
expect_error "not_there.ply" "$W/x.csv" -- track --dataset "$D" --scene 0 --mesh "$W/not_there.ply" --out "$W/x.csv"
expect_error "object-diameter" "$W/x.csv" -- track --dataset "$D" --scene 0 --depth none --object-diameter -1 --out "$W/x.csv"
expect_error "lifted_edge_jump_factor" "$W/x.csv" -- track --dataset "$D" --scene 0 --jump-lifted-factor 0.5 --out "$W/x.csv"
printf 'scene_id,im_id,obj_id,score,R,t,time\n0,0,1,1,1 0 0 0 1 0 0 0,0 0 500,0.1\n' > "$W/bad.csv"
expect_error "line 2" "$W/bad.json" -- eval --dataset "$D" --results "$W/bad.csv" --json "$W/bad.json"
expect_error "missing.csv" "" -- eval --dataset "$D" --results "$W/missing.csv"
expect_error "" "" -- synth --out "$W/s2" --scenes 0
cp -r "$D" "$W/broken"
printf 'not a png' > "$W/broken/test/000000/rgb/000002.png"
expect_error "000002.png" "$W/y.csv" -- track --dataset "$W/broken" --scene 0 --out "$W/y.csv"
echo "cli_test: all checks passed"
