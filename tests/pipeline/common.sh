# Helpers shared by the pipeline tests (sourced). Each test gets SYNTH, WORKER, EVAL and WORK.
set -euo pipefail
fail() { echo "FAIL: $*"; exit 1; }
command -v colmap >/dev/null || fail "colmap is not on PATH (run deploy/install-deps.sh)"
command -v python3 >/dev/null || fail "python3 is needed to read report.json"
# json FILE EXPR: prints python expression EXPR evaluated with r = the parsed FILE.
json() { python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print($2)" "$1"; }
# A PNG whose IHDR claims W x H RGB pixels (valid CRC) with no pixel data: a decompression bomb's
# header.
claiming_png() {
  python3 - "$1" "$2" "$3" <<'PY'
import struct, sys, zlib
path, w, h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
png += chunk(b"IEND", b"")
open(path, "wb").write(png)
PY
}
