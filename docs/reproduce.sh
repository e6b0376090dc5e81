#!/usr/bin/env bash
# Reproduce the published validation studies (docs/studies/*) and throughput numbers
# (docs/throughput.json). Run from the repository root on an otherwise idle machine:
#   bash docs/reproduce.sh
set -euo pipefail
# (what accuracy costs in time per scene: docs/accuracy-cost/reproduce.sh; the stability
# envelope of the hard cases: docs/stability.sh)
cd "$(dirname "$0")/.."
cargo build --release
bin=./target/release/mpmice
out=docs/studies
mkdir -p "$out"
# MPM: vibrating bar, velocity error vs resolution and wall time, both shape functions.
$bin study vibrating-bar --metric velocity_error --resolutions 16,32,64,128 --set shape_function=gimp --threads 1 --out "$out/vibrating-bar-gimp"
$bin study vibrating-bar --metric velocity_error --resolutions 8,16,32 --set shape_function=linear --threads 1 --out "$out/vibrating-bar-linear"
# MPM: the twin of the paper's pressurised cylinder, E_Σ against Lamé (192 cells: 11 min on one loaded thread).
$bin study cylinder-mpm --metric stress_error --resolutions 24,48,96,192 --threads 1 --out "$out/cylinder-mpm"
# ... and its σ_r, σ_θ profile against Lamé at the paper's Δx = 0.025 m (the paper's Fig. 2a).
$bin run cylinder-mpm --set output.vtk=false --threads 1 --quiet --out out/cylinder-mpm-48
cp out/cylinder-mpm-48/sigma_profile.csv out/cylinder-mpm-48/sigma_profile.svg "$out/cylinder-mpm/"
# MPM–ICE: the paper's pressurized cylinder (coupled), E_Σ against Lamé, and its σ profile at 48 cells.
$bin study cylinder --metric stress_error --resolutions 24,48,96 --threads 2 --out "$out/cylinder"
# (the fourth grid, 12 min: $bin run cylinder --set resolution=192 --set output.vtk=false --threads 2 --quiet --out out/cylinder-192)
# ... and the same with the bore's cut sub-cells seeded as clipped particles (fill = "clipped").
$bin study cylinder --metric stress_error --resolutions 24,48,96 --vary materials.0.fill=centre,clipped --threads 2 --out "$out/cylinder-fill"
$bin run cylinder --set output.vtk=false --threads 2 --quiet --out out/cylinder-48
cp out/cylinder-48/sigma_profile.csv out/cylinder-48/sigma_profile.svg "$out/cylinder/"
# MPM–ICE: the Rayleigh problem with an MPM plate (F6), against the plate's surface and the effective wall.
$bin study rayleigh-plate --metric l1_error --resolutions 20,40,80 --threads 2 --out "$out/rayleigh-plate"
$bin study rayleigh-plate --metric l1_error_effective_wall --resolutions 20,40,80 --threads 2 --out out/study-rayleigh-plate-effective-wall
cp out/study-rayleigh-plate-effective-wall/study.md "$out/rayleigh-plate/study-effective-wall.md"
cp out/study-rayleigh-plate-effective-wall/study.csv "$out/rayleigh-plate/study-effective-wall.csv"
# ICE: Sod (non-dimensional), first vs second order advection.
$bin study sod --metric l1_density --resolutions 100,200,400,800 --vary advection_order=1,2 --threads 1 --out "$out/sod"
# ICE: the reference implementation's own tube, grid for grid with its published L1 numbers.
$bin study sod-si --metric l1_density --resolutions 100,200,400,800 --vary cfl_all_axes=true,false --threads 1 --out "$out/sod-si"
# ICE: smooth advection, first vs second order.
$bin study advect --metric l1_error_vol_frac --resolutions 32,64,128,256 --vary advection_order=1,2 --threads 1 --out "$out/advect"
# ICE hard cases (issue #9): the wall layer with and without the artificial viscosity, the
# near-vacuum centre, LeBlanc's shock position.
$bin study wall-shock --metric wall_layer_cells --resolutions 100,200,400,800 --vary artificial_viscosity=0,1.2 --threads 2 --out "$out/wall-shock"
$bin study vacuum-tube --metric centre_density_error --resolutions 100,200,400,800 --threads 2 --out "$out/vacuum-tube"
$bin study leblanc --metric shock_speed_error --resolutions 100,200,400,800 --threads 2 --out "$out/leblanc"
# Throughput (2 threads).
{
  echo "["
  $bin bench bench-block --set resolution=128 --steps 200 --threads 2; echo ","
  $bin bench bench-block --set resolution=1024 --steps 20 --threads 2; echo ","
  $bin bench bench-block --set resolution=1024 --set shape_function=gimp --steps 20 --threads 2; echo ","
  $bin bench bench-gas --set resolution=256 --steps 50 --threads 2; echo ","
  $bin bench bench-gas --set resolution=1024 --steps 10 --threads 2; echo ","
  $bin bench bench-block-3d --set resolution=128 --steps 10 --threads 2; echo ","
  $bin bench bench-gas-3d --set resolution=128 --steps 5 --threads 2
  echo "]"
} > docs/throughput.json
