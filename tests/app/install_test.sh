#!/usr/bin/env bash
# The installed C++ package: `cmake --install` into a prefix, the example examples/track_video
# configured and built against it with find_package(grcpose), and its poses compared, bit for bit
# (shortest round-trip decimal text), with `grcpose track --poses-dir` on the same folder.
# Usage: install_test.sh <build dir> <source dir> <work dir>
set -u
B=$1 S=$2 W=$3
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$W" && mkdir -p "$W"
G=$B/src/grcpose/app/grcpose
cmake --install "$B" --prefix "$W/prefix" > "$W/install.log" 2>&1 || fail "cmake --install: $(tail -5 "$W/install.log")"
[ -f "$W/prefix/include/grcpose/grcpose.h" ] || fail "umbrella header not installed"
[ -f "$W/prefix/lib/cmake/grcpose/grcposeConfig.cmake" ] || fail "grcposeConfig.cmake not installed"
# The posterior adapter's libtorch module, where one was built: installed beside the libraries,
# and found there by the installed program (not in the build tree).
if [ -f "$B/lib/grcpose/libgrcpose_torch.so" ]; then
  [ -f "$W/prefix/lib/grcpose/libgrcpose_torch.so" ] || fail "libgrcpose_torch.so not installed"
  "$W/prefix/bin/grcpose" --version | grep -qF "posterior adapter: $W/prefix/lib/grcpose/" \
    || fail "the installed grcpose does not load the installed module: $("$W/prefix/bin/grcpose" --version)"
fi
cmake -S "$S/examples/track_video" -B "$W/example" -DCMAKE_PREFIX_PATH="$W/prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$W/example.log" 2>&1 || fail "example configure: $(tail -20 "$W/example.log")"
cmake --build "$W/example" -j 2 >> "$W/example.log" 2>&1 || fail "example build: $(tail -20 "$W/example.log")"
if [ -f "$B/lib/grcpose/libgrcpose_torch.so" ]; then
  grep -qF "grcpose torch module: $W/prefix/lib/grcpose/libgrcpose_torch.so" "$W/example.log" \
    || fail "grcposeConfig.cmake does not name the installed torch module"
fi
"$G" synth --out "$W/ds" --seed 4 --scenes 1 --frames 5 --width 320 --height 240 > /dev/null \
  || fail "synth failed"
python3 "$S/tests/app/make_ycb_folder.py" "$W/ds" "$W/seq" --first-mask-only || fail "YCB folder"
MESH=$W/ds/generated/obj_000001.ply TO_MODEL=$W/ds/generated/obj_000001_to_model.json
"$W/example/track_video" "$W/seq" "$MESH" "$TO_MODEL" > "$W/example_poses.txt" \
  || fail "track_video failed"
"$G" track --dataset "$W/seq" --mesh "$MESH" --mesh-to-model "$TO_MODEL" --out "$W/r.csv" \
  --poses-dir "$W/poses" > /dev/null 2>&1 || fail "grcpose track failed"
python3 - "$W/example_poses.txt" "$W/poses" <<'PY' || fail "the installed package's poses differ from grcpose track"
import os, sys
lines = [l.split() for l in open(sys.argv[1])]
files = sorted(os.listdir(sys.argv[2]))
assert len(lines) == len(files) == 5, (len(lines), len(files))
for line, name in zip(lines, files):
    cli = open(os.path.join(sys.argv[2], name)).read().split()
    assert line[1:17] == cli, (name, line[1:17], cli)
PY
echo "install_test: all checks passed"
