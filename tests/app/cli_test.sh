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

# Tracks run in parallel (ParallelFor over the tracks): the poses do not depend on --threads.
D2=$W/ds2
"$G" synth --out "$D2" --seed 5 --scenes 2 --frames 2 --width 320 --height 240 > /dev/null \
  || fail "synth of two scenes failed"
for t in 1 2; do
  "$G" track --dataset "$D2" --out "$W/threads$t.csv" --threads $t > /dev/null 2>&1 \
    || fail "track --threads $t failed"
done
[ "$(wc -l < "$W/threads1.csv")" -eq 5 ] || fail "two tracks of two frames should give 4 rows"
cmp -s <(cut -d, -f1-6 "$W/threads1.csv") <(cut -d, -f1-6 "$W/threads2.csv") \
  || fail "track results depend on --threads"

# Refinement (issue 14): every mode written, per-frame refine diagnostics finite; 0 iterations
# turns it off.
"$G" track --dataset "$D" --scene 0 --out "$W/rf.csv" --all-modes --refine-iters 20 \
  --refine-candidates 2 --diagnostics "$W/rf.json" > /dev/null 2>&1 || fail "track with refinement failed"
for m in causal smooth viterbi; do
  [ "$(wc -l < "$W/rf_$m.csv")" -eq 5 ] || fail "refined $m results should have 4 rows"
  grep -qi nan "$W/rf_$m.csv" && fail "NaN in the refined $m CSV"
done
python3 - "$W/rf.json" <<'PY' || fail "refine diagnostics are wrong"
import json, math, sys
frames = json.load(open(sys.argv[1]))[0]["frames"]
ran = [f["refine"] for f in frames if f["refine"]["ran"]]
assert ran, "refinement never ran"
for r in ran:
    assert math.isfinite(r["loss_before"]) and math.isfinite(r["loss_after"]), r
    assert not r["accepted"] or r["loss_after"] <= r["loss_before"], r
    assert 0 <= r["fusion_weight"] <= 1 and r["candidates_refined"] == 2, r
seen = [f["candidates"] for f in frames if "candidates" in f]
assert any(c["modes_refined"] > 0 for c in seen), "no leading mode was refined (--refine-modes)"
# 8 leading modes (given masks), plus H_prop's leading pose when it is not one of them.
assert all(0 <= c["modes_accepted"] <= c["modes_refined"] <= 8 + (c["propagated"] > 0) for c in seen), seen
PY
"$G" track --dataset "$D" --scene 0 --out "$W/r0.csv" --refine-iters 0 --diagnostics "$W/r0.json" \
  > /dev/null 2>&1 || fail "track --refine-iters 0 failed"
python3 -c "import json,sys; sys.exit(any(f['refine']['ran'] or f.get('candidates', {}).get('modes_refined', 0) for f in json.load(open(sys.argv[1]))[0]['frames']))" \
  "$W/r0.json" || fail "--refine-iters 0 still refined"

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

# Masks on the first frame only (as FoundationPose users have them): a warning says so, the
# tracker predicts the others, and --masks-out writes the masks it used.
mkdir -p "$W/masks1"
cp "$D/test/000000/mask_visib/000000_000000.png" "$W/masks1/000000_000001.png"
"$G" track --dataset "$D" --scene 0 --masks "$W/masks1" --out "$W/m1.csv" --masks-out "$W/m1_masks" \
  > /dev/null 2> "$W/m1.err" || fail "track with a first-frame mask failed: $(cat "$W/m1.err")"
grep -q "1 of 4 frames have a mask; the other 3 get masks predicted" "$W/m1.err" \
  || fail "no warning about missing masks: $(cat "$W/m1.err")"
[ "$(ls "$W/m1_masks" | wc -l)" -eq 4 ] || fail "expected 4 files in --masks-out"
[ "$(wc -l < "$W/m1.csv")" -eq 5 ] || fail "first-frame-mask results should have 4 rows"
ls "$W" | grep -q partial && fail "--masks-out left a staging folder behind"
"$G" track --dataset "$D" --scene 0 --masks "$W/masks1" --masks-mode every --out "$W/m2.csv" \
  > /dev/null 2> "$W/m2.err" || fail "track --masks-mode every failed"
grep -q "count as 'object not visible'" "$W/m2.err" || fail "no warning for --masks-mode every"

# Proxy depth with a generated mesh: without --mesh-to-model a warning says the translations are
# in the reconstruction's units; with it the poses are metric (no warning).
"$G" track --dataset "$D" --scene 0 --depth proxy --mesh "$D/generated/obj_{obj_id}.ply" \
  --out "$W/p1.csv" > /dev/null 2> "$W/p1.err" || fail "track --depth proxy failed: $(cat "$W/p1.err")"
grep -q "units of the depth reconstruction" "$W/p1.err" || fail "no proxy scale warning: $(cat "$W/p1.err")"
"$G" track --dataset "$D" --scene 0 --depth proxy --mesh "$D/generated/obj_{obj_id}.ply" \
  --mesh-to-model "$D/generated/obj_{obj_id}_to_model.json" --out "$W/p2.csv" > /dev/null \
  2> "$W/p2.err" || fail "track --depth proxy --mesh-to-model failed: $(cat "$W/p2.err")"
grep -q "units of the depth reconstruction" "$W/p2.err" && fail "proxy warning despite --mesh-to-model"
[ "$(wc -l < "$W/p2.csv")" -eq 5 ] || fail "proxy results should have 4 rows"
grep -qi nan "$W/p2.csv" && fail "NaN in the proxy CSV"

# --model-cache: the second run loads the object model and tracks the same poses.
"$G" track --dataset "$D" --scene 0 --model-cache "$W/models" --out "$W/c1.csv" > /dev/null 2>&1 \
  || fail "track with --model-cache failed"
[ "$(ls "$W/models" | grep -c '\.grcpose-model$')" -eq 1 ] || fail "expected one model cache file"
"$G" track --dataset "$D" --scene 0 --model-cache "$W/models" --out "$W/c2.csv" > /dev/null 2>&1 \
  || fail "second track with --model-cache failed"
diff <(cut -d, -f1-6 "$W/c1.csv") <(cut -d, -f1-6 "$W/c2.csv") > /dev/null \
  || fail "poses differ when the model comes from the cache"
diff <(cut -d, -f1-6 "$W/c1.csv") <(cut -d, -f1-6 "$W/r.csv") > /dev/null \
  || fail "poses with --model-cache differ from those without"

# --adapt (posterior adapter, nn/): with libtorch it writes the adapted mode, the loss curve and a
# bank that grcpose adapt reads; without libtorch it is a clear error (exit 2).
if "$G" adapt --help > /dev/null 2>&1 && "$G" track --dataset "$D" --scene 0 --model-cache "$W/models" \
    --out "$W/a.csv" --adapt --adapt-steps 2 --all-modes --bank-out "$W/bank.bin" \
    --diagnostics "$W/a.json" > /dev/null 2> "$W/a.err"; then
  for f in a.csv a_adapt.csv a_adapt_raw.csv a_smooth.csv bank.bin; do
    [ -s "$W/$f" ] || fail "track --adapt did not write $f"
  done
  grep -q '"loss_curve"' "$W/a.json" || fail "no loss curve in the diagnostics of --adapt"
  "$G" adapt --bank "$W/bank.bin" --out "$W/b.csv" --adapt-steps 1 > /dev/null 2>&1 \
    || fail "grcpose adapt on the stored bank failed"
  [ -s "$W/b_parent.csv" ] && [ -s "$W/b_raw.csv" ] || fail "grcpose adapt wrote no parent / raw"
  # --adapt-release parent: the released pose starts from the geometric parent's row, which the
  # NMS'd bank leaves unfused; the default starts from the adapted MAP's (Algorithm 1 line 16).
  "$G" adapt --bank "$W/bank.bin" --out "$W/p.csv" --adapt-steps 1 --adapt-release parent \
    --diagnostics "$W/p.json" > /dev/null 2>&1 || fail "grcpose adapt --adapt-release parent failed"
  grep -q '"release": *"parent"' "$W/p.json" || fail "the diagnostics do not name the release"
  grep -q '"release_row"' "$W/p.json" || fail "the diagnostics give no release row"
  expect_error "adapt-release" "$W/q.csv" -- adapt --bank "$W/bank.bin" --out "$W/q.csv" \
    --adapt-release best
  head -c 100 "$W/bank.bin" > "$W/short.bin"
  expect_error "short.bin" "$W/s.csv" -- adapt --bank "$W/short.bin" --out "$W/s.csv"
  # The module is loaded at run time: without a usable one --adapt names the file it tried.
  GRCPOSE_TORCH_MODULE=$W/no_module.so expect_error "no_module.so" "$W/m.csv" -- track \
    --dataset "$D" --scene 0 --adapt --out "$W/m.csv"
  "$G" --version | grep -q "posterior adapter: /" || fail "--version names no adapter module"
else
  grep -q "libtorch" "$W/a.err" || fail "track --adapt failed: $(cat "$W/a.err")"
  expect_error "libtorch" "$W/a.csv" -- track --dataset "$D" --scene 0 --adapt --out "$W/a.csv"
fi

# Bad inputs.
expect_error "not_there" "$W/x.csv" -- track --dataset "$W/not_there" --scene 0 --out "$W/x.csv"
expect_error "not_there.ply" "$W/x.csv" -- track --dataset "$D" --scene 0 --mesh "$W/not_there.ply" --out "$W/x.csv"
expect_error "object-diameter" "$W/x.csv" -- track --dataset "$D" --scene 0 --depth none --object-diameter -1 --out "$W/x.csv"
expect_error "refine" "$W/x.csv" -- track --dataset "$D" --scene 0 --refine-iters -1 --out "$W/x.csv"
expect_error "refine" "$W/x.csv" -- track --dataset "$D" --scene 0 --refine-candidates -2 --out "$W/x.csv"
expect_error "refine_modes" "$W/x.csv" -- track --dataset "$D" --scene 0 --refine-modes -1 --out "$W/x.csv"
expect_error "num_views" "$W/x.csv" -- track --dataset "$D" --scene 0 --mode-views-count 0 --out "$W/x.csv"
expect_error "lifted_edge_jump_factor" "$W/x.csv" -- track --dataset "$D" --scene 0 --jump-lifted-factor 0.5 --out "$W/x.csv"
printf 'scene_id,im_id,obj_id,score,R,t,time\n0,0,1,1,1 0 0 0 1 0 0 0,0 0 500,0.1\n' > "$W/bad.csv"
expect_error "line 2" "$W/bad.json" -- eval --dataset "$D" --results "$W/bad.csv" --json "$W/bad.json"
expect_error "missing.csv" "" -- eval --dataset "$D" --results "$W/missing.csv"
expect_error "" "" -- synth --out "$W/s2" --scenes 0
cp -r "$D" "$W/broken"
printf 'not a png' > "$W/broken/test/000000/rgb/000002.png"
expect_error "000002.png" "$W/y.csv" -- track --dataset "$W/broken" --scene 0 --on-bad-frame fail --out "$W/y.csv"

# Bad frames in the middle of a sequence: a truncated RGB, a missing depth, an 8-bit depth, a
# wrong-size mask and an invalid K. Skipped with a warning each; every other frame has a row.
B=$W/bad_frames
"$G" synth --out "$B" --seed 5 --scenes 1 --frames 16 --width 320 --height 240 > /dev/null \
  || fail "synth (bad frames) failed"
S=$B/test/000000
"$G" track --dataset "$B" --scene 0 --out "$W/clean.csv" --diagnostics "$W/clean.json" > /dev/null 2>&1 \
  || fail "track of the undamaged sequence failed"
python3 - "$S" <<'PY' || fail "could not damage the frames"
import json, struct, sys, zlib
s = sys.argv[1]
def grey8_png(path, w, h):
    raw = b"".join(b"\x00" + bytes([128]) * w for _ in range(h))
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
data = open(f"{s}/rgb/000003.png", "rb").read()
open(f"{s}/rgb/000003.png", "wb").write(data[: len(data) // 3])
import os
os.remove(f"{s}/depth/000005.png")
grey8_png(f"{s}/depth/000007.png", 320, 240)
grey8_png(f"{s}/mask_visib/000009_000000.png", 100, 80)
cams = json.load(open(f"{s}/scene_camera.json"))
cams["11"]["cam_K"][0] = None
json.dump(cams, open(f"{s}/scene_camera.json", "w"))
PY
"$G" track --dataset "$B" --scene 0 --max-bad-fraction 0.4 --out "$W/bf.csv" \
  --diagnostics "$W/bf.json" > /dev/null 2> "$W/bf.err" || fail "track with bad frames failed: $(cat "$W/bf.err")"
[ "$(grep -c 'warning: skipping frame' "$W/bf.err")" -eq 5 ] || fail "expected 5 skip warnings: $(cat "$W/bf.err")"
grep -q 'skipped 5 bad frame' "$W/bf.err" || fail "no summary line of skipped frames"
for f in 000003.png 000005.png 000007.png 000009_000000.png "im_id 11"; do
  grep -q "$f" "$W/bf.err" || fail "no warning names $f"
done
python3 - "$W/bf.csv" "$W/bf.json" "$W/clean.json" <<'PY' || fail "results with bad frames are wrong"
import json, math, sys
rows = [l.strip().split(",") for l in open(sys.argv[1]).readlines()[1:]]
ims = sorted(int(r[1]) for r in rows)
assert ims == [0, 1, 2, 4, 6, 8, 10, 12, 13, 14, 15], ims
for r in rows:
    assert all(math.isfinite(float(v)) for f in r[3:] for v in f.split()), r
frames = json.load(open(sys.argv[2]))[0]["frames"]
assert sorted(f["im_id"] for f in frames if f.get("skipped")) == [3, 5, 7, 9, 11]
clean = json.load(open(sys.argv[3]))[0]["frames"]
resets, clean_resets = sum(bool(f.get("reset")) for f in frames), sum(f["reset"] for f in clean)
assert resets <= clean_resets + 1, f"reset storm around skipped frames: {resets} vs {clean_resets}"
PY
expect_error "000003.png" "$W/bf2.csv" -- track --dataset "$B" --scene 0 --on-bad-frame fail --out "$W/bf2.csv"
expect_error "more than 25%" "$W/bf3.csv" -- track --dataset "$B" --scene 0 --out "$W/bf3.csv"
echo "cli_test: all checks passed"
