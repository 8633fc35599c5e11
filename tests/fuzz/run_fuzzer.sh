#!/usr/bin/env bash
# Runs one libFuzzer target on RUNS inputs from seed 1, for at most SECONDS (ctest's fuzz
# label): the same inputs every time, so a finding is no flake. Builds the `fuzz` preset's
# fuzzers (clang, ASan + UBSan + libFuzzer, build-fuzz/) if they are missing or stale, makes a
# seed corpus from the simulator's tiny capture, and runs the fuzzer on it. A crash, leak,
# timeout or sanitizer report fails the test; the reproducer is kept in WORK/TARGET/ (turn it into
# a regression test).
# usage: run_fuzzer.sh TARGET RUNS SECONDS SOURCE_DIR SYNTH_BIN WORK
set -euo pipefail
target=$1 runs=$2 seconds=$3 src=$4 synth=$5 work=$6
mkdir -p "$work"
(
  flock 9
  cd "$src"
  if [ ! -f build-fuzz/CMakeCache.txt ]; then
    cmake --preset fuzz > "$work/configure.log" 2>&1 || { cat "$work/configure.log"; exit 1; }
  fi
  cmake --build --preset fuzz --target fuzzers > "$work/build.log" 2>&1 \
    || { tail -50 "$work/build.log"; exit 1; }
  # Seeds, once: the simulator's own files, cut to what libFuzzer reads (-max_len).
  if [ ! -d "$work/seeds" ]; then
    rm -rf "$work/capture" "$work/seeds.tmp"
    "$synth" --preset tiny --photos 2 --out "$work/capture" --log-level warn > /dev/null
    truth=$work/capture/truth
    mkdir -p "$work/seeds.tmp"/{fuzz_ply,fuzz_colmap,fuzz_json,fuzz_ingest,fuzz_requests}
    head -c 20000 "$truth/mesh.ply" > "$work/seeds.tmp/fuzz_ply/truth.ply"
    printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' \
      > "$work/seeds.tmp/fuzz_ply/triangle.ply"
    { printf '\0'; cat "$truth/sparse/cameras.txt"; printf '\n@@@\n'; cat "$truth/sparse/images.txt"
      printf '\n@@@\n'; cat "$truth/sparse/points3D.txt"; } > "$work/seeds.tmp/fuzz_colmap/text"
    { printf '\0'; cat "$truth/materials.json"; } > "$work/seeds.tmp/fuzz_json/materials"
    { printf '\1'; cat "$truth/flash.json"; } > "$work/seeds.tmp/fuzz_json/flash"
    { printf '\2'; cat "$work/capture/scene.json"; } > "$work/seeds.tmp/fuzz_json/scene"
    { printf '\0'; cat "$work/capture/photos/IMG_0001.jpg"; } > "$work/seeds.tmp/fuzz_ingest/jpeg"
    printf '\0\x0a\x03cup' > "$work/seeds.tmp/fuzz_requests/create"
    mv "$work/seeds.tmp" "$work/seeds"
  fi
) 9> "$work/.lock"

binary=$src/build-fuzz/bin/$target
out=$work/$target
rm -rf "$out" && mkdir -p "$out/corpus"
cp "$work/seeds/$target"/* "$out/corpus/"
cd "$out"
# LSAN_OPTIONS: leaks inside Debian's libraries that no caller can avoid (lsan.supp says which).
# -timeout: one input may take at most 10 s (an image decode); -rss_limit_mb: a reader must not
# allocate without bound on a short input.
LSAN_OPTIONS="suppressions=$src/tests/fuzz/lsan.supp:print_suppressions=0" \
  "$binary" -seed=1 -runs="$runs" -max_total_time="$seconds" -max_len=65536 -timeout=10 \
  -rss_limit_mb=2048 \
  -print_final_stats=1 corpus > fuzz.log 2>&1 || {
  tail -60 fuzz.log
  echo "FAIL: $target found a crash; the input is in $out (crash-*, leak-*, timeout-*)"
  exit 1
}
grep -E "stat::number_of_executed_units|stat::peak_rss_mb" fuzz.log || true
echo "$target: $(grep -c . <(ls corpus)) inputs in the corpus, no crash in $runs runs"
