#!/usr/bin/env bash
# Instructions and main-memory traffic per unit-step of the benchmark scenes, from valgrind's
# cachegrind with a 32 MiB last-level cache (this machine's LL size; repeatable, unlike
# wall time or the VM's absent hardware counters): the difference of a 5-step and a 2-step
# `mpmice bench` run at 1 thread, so set-up cancels, divided by 3 steps and by the scene's
# particles (bench-block*) or cells (bench-gas*). Bytes = 64 × (LL read + write misses).
#
#   bash docs/count-bytes.sh [BINARY] [N2D] [N3D]   (defaults: target/release/mpmice, 512, 64)
#
# N2D = 512 gives working sets of 60–80 MB, past the LL cache like n = 1024's.
set -euo pipefail
BIN=${1:-target/release/mpmice}
N=${2:-512}
N3=${3:-64}
command -v valgrind >/dev/null || { echo "needs valgrind (apt install valgrind)" >&2; exit 1; }
count() { # scene n units extra-args...
  local scene=$1 n=$2 units=$3; shift 3
  local out totals=()
  for steps in 2 5; do
    out=$(mktemp)
    valgrind --tool=cachegrind --cache-sim=yes --LL=33554432,16,64 --cachegrind-out-file="$out" \
      "$BIN" bench "$scene" --set "resolution=$n" "$@" --steps "$steps" --threads 1 >/dev/null 2>&1
    totals+=("$(awk '/^summary:/ {print $2, $7, $10}' "$out")")
    rm -f "$out"
  done
  python3 - "$scene $* n=$n" "$units" "${totals[0]}" "${totals[1]}" <<'PY'
import sys
name, units = sys.argv[1], 3 * int(sys.argv[2])
a, b = (list(map(int, t.split())) for t in sys.argv[3:5])
ir, rd, wr = ((y - x) / units for x, y in zip(a, b))
print(f"{name}: {ir:.0f} instructions, {64 * (rd + wr):.0f} B ({64 * rd:.0f} read misses, {64 * wr:.0f} write misses) per unit-step")
PY
}
count bench-block "$N" $((N * N))
count bench-block "$N" $((N * N)) --set shape_function=gimp
count bench-gas "$N" $((N * N))
count bench-block-3d "$N3" $((N3 * N3 * N3))
count bench-gas-3d "$N3" $((N3 * N3 * N3))
