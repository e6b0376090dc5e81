#!/usr/bin/env bash
# Instructions per unit-step of a benchmark scene, counted by valgrind's callgrind (repeatable
# whatever else the machine does, unlike wall time): the difference of a 30-step and a 10-step
# `mpmice bench` run at 1 thread, so set-up and warm-up cancel, divided by 20 steps and by the
# scene's particles (bench-block) or cells (bench-gas).
#
#   bash docs/count-instructions.sh [BINARY] [N]      (defaults: target/release/mpmice, 128)
#
# Compare two builds by running it with each binary (e.g. one built in a `git worktree` of
# the older commit).
set -euo pipefail
BIN=${1:-target/release/mpmice}
N=${2:-128}
command -v valgrind >/dev/null || { echo "needs valgrind (apt install valgrind)" >&2; exit 1; }
count() { # scene units extra-args...
  local scene=$1 units=$2; shift 2
  local out totals=()
  for steps in 10 30; do
    out=$(mktemp)
    valgrind --tool=callgrind --callgrind-out-file="$out" "$BIN" bench "$scene" \
      --set "resolution=$N" "$@" --steps "$steps" --threads 1 >/dev/null 2>&1
    totals+=("$(callgrind_annotate "$out" | awk '/PROGRAM TOTALS/ && !done {gsub(",", "", $1); print $1; done = 1}')")
    rm -f "$out"
  done
  python3 -c "print(f'$scene $* n=$N: {(${totals[1]} - ${totals[0]}) / 20 / $units:.1f} instructions per unit-step')"
}
count bench-gas $((N * N))
count bench-block $((N * N))
count bench-block $((N * N)) --set shape_function=gimp
