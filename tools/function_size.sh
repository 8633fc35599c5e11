#!/usr/bin/env bash
# Functions over the house limits: more than 120 lines, or more than 6 parameters (group them in
# a struct). clang-tidy's readability-function-size over the given sources (default: worker/),
# with the release build's compile_commands.json.
#   tools/function_size.sh [FILE.cc|DIR ...]
set -euo pipefail
cd "$(dirname "$0")/.."
[[ -f build/compile_commands.json ]] || { echo "build/compile_commands.json missing: run cmake --preset release first" >&2; exit 2; }
mapfile -t files < <(git ls-files -- "${@:-worker}" | grep '\.cc$')
config='{CheckOptions: [{key: readability-function-size.LineThreshold, value: 120},
                        {key: readability-function-size.ParameterThreshold, value: 6}]}'
found=0
for f in "${files[@]}"; do
  out=$(clang-tidy-14 -p build --quiet --checks='-*,readability-function-size' --config="$config" \
          "$f" 2>/dev/null | grep -E "warning: function|note: [0-9]+ (lines|parameters)" || true)
  [[ -z "$out" ]] && continue
  found=1
  # "FILE:LINE: NAME: N lines (threshold 120)" per exceeded limit.
  awk -v file="$f" '
    /warning: function/ { split($0, a, ":"); line = a[2]; match($0, /function .[^ ]+./); name = substr($0, RSTART + 10, RLENGTH - 12) }
    /note: [0-9]+ (lines|parameters)/ { sub(/.*note: /, ""); print file ":" line ": " name ": " $0 }' <<<"$out"
done
exit $found
