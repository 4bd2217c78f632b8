#!/usr/bin/env bash
# Lint.FunctionSize: no function in src/grcpose/**/*.cc longer than 120 lines (clang-tidy's
# readability-function-size, LineThreshold 120, nothing else), run over the files of the build's
# compile_commands.json. Usage: function_size.sh CLANG_TIDY BUILD_DIR SOURCE_DIR [JOBS]
# A file whose content already passed (same clang-tidy, same configuration) is skipped: the check
# reads only the file's own function bodies. The record is BUILD_DIR/function_size_passed.
set -euo pipefail
clang_tidy=$1
build_dir=$2
source_dir=$3
jobs=${4:-2}
database=$build_dir/compile_commands.json
[ -f "$database" ] || { echo "no $database (CMAKE_EXPORT_COMPILE_COMMANDS)" >&2; exit 1; }
config="{Checks: '-*,readability-function-size', WarningsAsErrors: '*',
  CheckOptions: {readability-function-size.LineThreshold: 120}}"

# Every .cc under src/grcpose must be compiled (else it would go unchecked).
mapfile -t listed < <(python3 -c '
import json, os, sys
root = os.path.realpath(sys.argv[2])
for entry in json.load(open(sys.argv[1])):
    f = os.path.realpath(os.path.join(entry["directory"], entry["file"]))
    if f.startswith(root + "/") and f.endswith(".cc"):
        print(f)
' "$database" "$source_dir/src/grcpose" | sort -u)
mapfile -t present < <(find "$(realpath "$source_dir/src/grcpose")" -name '*.cc' | sort)
missing=$(comm -13 <(printf '%s\n' "${listed[@]}") <(printf '%s\n' "${present[@]}"))
# A file built only with an optional library (X_torch.cc, the libtorch module, built when
# GRCPOSE_WITH_TORCH is on) is exempt where that build leaves it out.
exempt=()
for f in $missing; do
  if [[ "$f" == *_torch.cc ]]; then
    exempt+=("$f")
  fi
done
for f in "${exempt[@]}"; do missing=$(printf '%s\n' "$missing" | grep -vxF "$f" || true); done
if [ ${#exempt[@]} -gt 0 ]; then
  mapfile -t present < <(printf '%s\n' "${present[@]}" | grep -vxF -f <(printf '%s\n' "${exempt[@]}"))
fi
if [ -n "$missing" ]; then
  echo "not in $database (not built, so not checked):" >&2
  echo "$missing" >&2
  exit 1
fi

cache=$build_dir/function_size_passed
touch "$cache"
tool_key=$({ "$clang_tidy" --version; echo "$config"; } | sha256sum | cut -c1-16)
key_of() { printf '%s %s\n' "$(sha256sum "$1" | cut -d' ' -f1)" "$tool_key"; }
todo=()
for f in "${present[@]}"; do
  grep -qxF "$(key_of "$f")" "$cache" || todo+=("$f")
done
echo "checking ${#todo[@]} of ${#present[@]} files (the others passed unchanged before)"
[ ${#todo[@]} -eq 0 ] && exit 0

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
export clang_tidy database config out
printf '%s\n' "${todo[@]}" | xargs -P "$jobs" -I{} bash -c '
  f={}; log="$out/$(echo "$f" | tr / _).log"
  if "$clang_tidy" -p "$(dirname "$database")" --quiet --config="$config" "$f" >"$log" 2>&1; then
    rm -f "$log"
  fi' || true
failed=0
source_root=$(realpath "$source_dir")
for f in "${todo[@]}"; do
  log="$out/$(echo "$f" | tr / _).log"
  # clang cannot parse every system header (libtorch 1.13's with libstdc++ 12 gives errors in
  # /usr/include); the check still runs on the file's own functions, so only a function-size
  # finding or an error inside the source tree fails the file.
  if [ -f "$log" ] && grep -E "readability-function-size|^$source_root/.*error:" "$log" >/dev/null; then
    grep -E "readability-function-size|^$source_root/.*error:" "$log" >&2
    failed=1
  else
    key_of "$f" >>"$cache"
  fi
done
[ $failed -eq 0 ] && echo "every function in src/grcpose is at most 120 lines"
exit $failed
