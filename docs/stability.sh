#!/usr/bin/env bash
# The stability envelope (issue #9 E): each hard case pushed along the one setting that makes
# it hard, run with the invariant watch of validation.md §3.0 on, and its outcome recorded —
# `ok` (every step inside the invariants) or the named diagnosis it stopped with. Writes
# docs/stability-envelope.md (the table docs/stability.md reads). Run from the repository
# root:  bash docs/stability.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
bin=./target/release/mpmice
out=$(mktemp -d)
table=docs/stability-envelope.md
echo "| case | setting | status | steps | wall (s) |" > "$table"
echo "|---|---|---|---:|---:|" >> "$table"
# case <scene> <label> [--set k=v]...
case_() {
  local scene=$1 label=$2; shift 2
  local dir="$out/$scene-$(echo "$label" | tr -c 'a-zA-Z0-9' '_')"
  "$bin" run "$scene" --quiet --force --out "$dir" --set output.vtk=false --set watch_invariants=true "$@" >/dev/null 2>&1 || true
  python3 - "$dir/summary.json" "$scene" "$label" >> "$table" <<'PY'
import json, sys
try:
    s = json.load(open(sys.argv[1]))
    status = s["status"].replace("|", "/")
    if len(status) > 160:
        status = status[:160] + "…"
    print(f"| `{sys.argv[2]}` | {sys.argv[3]} | {status} | {s['steps']} | {s['wall_seconds']:.2f} |")
except Exception as e:
    print(f"| `{sys.argv[2]}` | {sys.argv[3]} | refused or no summary ({e}) | — | — |")
PY
}
# two gases across a material interface: pressure ratio, with both exchanges and without
for ratio in 1e5 1e6 1e7 1e8; do
  pr=$(python3 -c "print(101325/$ratio)"); tr=$(python3 -c "print(101325/$ratio/((5/3-1)*0.117683*3115.6))")
  case_ two-gas-interface "p_L/p_R = $ratio" --set "materials.1.regions.0.pressure=$pr" --set "materials.1.regions.0.temperature=$tr" --set "analysis.right.p=$pr"
done
pr=$(python3 -c "print(101325/1e5)"); tr=$(python3 -c "print(101325/1e5/((5/3-1)*0.117683*3115.6))")
case_ two-gas-interface "p_L/p_R = 1e5, no exchange" --set "materials.1.regions.0.pressure=$pr" --set "materials.1.regions.0.temperature=$tr" --set "analysis.right.p=$pr" --set 'effects=["fluid_flow"]' --set 'exchange.momentum=[]' --set 'exchange.heat=[]'
# density ratio of a solid at rest in air
for rho in 8900 2e4 1e5 1e6; do case_ steel-disk-in-air "solid density $rho kg/m³" --set "materials.0.density=$rho"; done
# stiff exchange
for k in 1e12 1e15 1e18 1e20; do case_ stiff-exchange "K = $k" --set "exchange.momentum=[$k]"; done
# impact speed of the colliding disks (×1 = the default 0.1 m/s)
for f in 1 2 3 5 15 30; do
  v=$(python3 -c "print(0.1*$f)")
  case_ colliding-disks "impact ×$f" --set "materials.0.regions.0.velocity=[$v,$v,0.0]" --set "materials.0.regions.1.velocity=[-$v,-$v,0.0]"
done
# a solid leaving its cells: speed
for v in 1 5 20 50; do case_ steel-disk-in-air "disk moving at $v m/s" --set "materials.0.regions.0.velocity=[$v, 0.0, 0.0]"; done
# a solid in tension inside gas: stretch rate
for a in 0.05 0.5 5; do
  case_ steel-disk-in-air "disk stretched, amplitude $a m/s" --set "materials.0.regions.0.velocity_profile={ type = \"sine_x\", amplitude = $a, wavenumber = 7.853981633974483, origin = 0.5 }"
done
# a heavy piston driven into a gas column: drive pressure (the scene's 3 atm, then ×10)
for p in 303975.0 3039750.0; do
  case_ adiabatic-piston "drive $p Pa" --set "domain.boundaries.x_upper={ type = \"dirichlet\", pressure = $p, temperature = 300.0 }"
done
# supersonic translation of a solid with its gas (Mach 3)
case_ solid-translation "u = 1000 m/s" --set 'materials.0.regions.0.velocity=[1000.0,0.0,0.0]' --set 'materials.1.regions.0.velocity=[1000.0,0.0,0.0]' --set 'analysis.velocity=[1000.0,0.0,0.0]' --set 'domain.boundaries.x_lower={ type = "dirichlet", velocity = [1000.0, 0.0, 0.0], pressure = 101325.0, temperature = 300.0 }'
# strong shocks and near vacuum
case_ leblanc "pressure ratio 1e9, 800 cells" --set resolution=800
case_ vacuum-tube "u = ∓2, 800 cells" --set resolution=800
case_ wall-shock "cold gas into a wall, no artificial viscosity" --set artificial_viscosity=0
case_ three-gases "three gases, K = H = 1e9"
rm -rf "$out"
echo "wrote $table"
