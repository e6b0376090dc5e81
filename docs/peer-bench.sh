#!/usr/bin/env bash
# Throughput side by side with the yardsticks of ../shared/peer-bench (issue #10): our
# `bench-block` (linear and uGIMP) and `bench-gas` against the C codes built on this
# machine, in the same run, alternating, ROUNDS times (absolute figures drift by ±15 % on
# these VMs; only same-run ratios compare). 2 threads, f64 on our side, n = 1024.
# Run from the repository root on an otherwise idle machine:
#   bash docs/peer-bench.sh            # 3 rounds
#   ROUNDS=5 TAICHI=1 bash docs/peer-bench.sh   # also the Taichi script (pip installs taichi)
# Each round also runs bench-block at n = 128 (in cache) against the C code at n = 128, the 3D
# benches at n = 128, and the memory bandwidth (docs/bandwidth.c, the STREAM triad) once.
# Writes docs/peer-bench.jsonl (one JSON line per measurement) and docs/peer-bench.md.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${ROUNDS:-3}
peer=${PEER_DIR:-../shared/peer-bench}
work=target/peer
mkdir -p "$work"
cargo build --release -q
bin=./target/release/mpmice
gcc -O3 -march=native -fopenmp -DPRIVATE_GRID -DUSE_F64 "$peer/mpm_ref.c" -o "$work/mpm_ref_f64" -lm
gcc -O3 -march=native -fopenmp "$peer/euler_ref.c" -o "$work/euler_ref" -lm
gcc -O2 -fopenmp docs/bandwidth.c -o "$work/bandwidth"
if [ "${TAICHI:-0}" = 1 ] && [ ! -x "$work/venv/bin/python" ]; then
  python3 -m venv "$work/venv" && "$work/venv/bin/pip" install -q taichi==1.7.4 numpy
fi
out=docs/peer-bench.jsonl
: > "$out"
# one JSON object per measurement (ours prints it over several lines, the C codes on their last)
tag() { python3 -c "
import json, sys
t = sys.stdin.read().strip()
try:
    d = json.loads(t)
except ValueError:
    d = json.loads(t.splitlines()[-1])
d['round'] = $1
d['who'] = '$2'
print(json.dumps(d))"; }
for r in $(seq 1 "$rounds"); do
  echo "round $r of $rounds" >&2
  $bin bench bench-block --set resolution=1024 --steps 50 --threads 2 | tag "$r" ours-block-linear >> "$out"
  OMP_NUM_THREADS=2 "$work/mpm_ref_f64" 1024 50 5 linear 3 | tag "$r" c-mpm-f64 >> "$out"
  $bin bench bench-block --set resolution=1024 --set shape_function=gimp --steps 50 --threads 2 | tag "$r" ours-block-gimp >> "$out"
  $bin bench bench-gas --set resolution=1024 --steps 20 --threads 2 | tag "$r" ours-gas >> "$out"
  OMP_NUM_THREADS=2 "$work/euler_ref" 1024 20 2 2 3 | tag "$r" c-euler-f32 >> "$out"
  $bin bench bench-block --set resolution=128 --steps 2000 --threads 2 | tag "$r" ours-block-linear-128 >> "$out"
  OMP_NUM_THREADS=2 "$work/mpm_ref_f64" 128 2000 50 linear 3 | tag "$r" c-mpm-f64-128 >> "$out"
  $bin bench bench-block-3d --set resolution=128 --steps 10 --threads 2 | tag "$r" ours-block-3d-128 >> "$out"
  $bin bench bench-gas-3d --set resolution=128 --steps 5 --threads 2 | tag "$r" ours-gas-3d-128 >> "$out"
  OMP_NUM_THREADS=2 "$work/bandwidth" | tag "$r" triad-bytes >> "$out"
  if [ "${TAICHI:-0}" = 1 ]; then
    "$work/venv/bin/python" "$peer/bench_mpm_taichi.py" --n 1024 --steps 50 --warmup 5 --repeats 3 --threads 2 --shape linear | tag "$r" taichi-mpm >> "$out"
  fi
done
python3 - "$out" > docs/peer-bench.md <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
def rate(d):
    for k in ("particle_steps_per_second", "particle_steps_per_s_median"):
        if d.get(k):
            return d[k]
    return (d.get("cell_steps_per_second") or d.get("cell_steps_per_s_median")
            or d.get("bytes_per_second"))
by = {}
for d in rows:
    by.setdefault(d["who"], {})[d["round"]] = rate(d)
rounds = sorted({d["round"] for d in rows})
print("# Throughput next to the peer yardsticks (same run, alternating)\n")
print("Produced by `bash docs/peer-bench.sh` (2 threads; n = 1024 unless the name says 128);")
print("M steps/s per round (`triad-bytes`: GB/s of the STREAM triad), then the same-round ratio")
print("ours / yardstick.\n")
print("| who | " + " | ".join(f"round {r}" for r in rounds) + " | median |")
print("|---|" + "---:|" * (len(rounds) + 1))
for who, v in by.items():
    vals = [v.get(r) for r in rounds]
    unit = 1e9 if who == "triad-bytes" else 1e6
    print(f"| {who} | " + " | ".join(f"{x/unit:.2f}" if x else "" for x in vals)
          + f" | {statistics.median([x for x in vals if x])/unit:.2f} |")
print()
for ours, yard in [("ours-block-linear", "c-mpm-f64"), ("ours-block-gimp", "c-mpm-f64"),
                   ("ours-block-linear", "taichi-mpm"), ("ours-gas", "c-euler-f32"),
                   ("ours-block-linear-128", "c-mpm-f64-128")]:
    if ours in by and yard in by:
        ratios = [by[ours][r] / by[yard][r] for r in rounds if r in by[ours] and r in by[yard]]
        print(f"- {ours} / {yard}: " + ", ".join(f"{x:.2f}" for x in ratios)
              + f" (median {statistics.median(ratios):.2f})")
PY
cat docs/peer-bench.md
