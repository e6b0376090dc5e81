#!/usr/bin/env bash
# What accuracy costs in time, per scene: each study varies the option that matters most for
# that scene (advection order, shape function) over a range of resolutions and writes
# study.md / study.csv / study.svg (error against wall-clock time and against resolution)
# into docs/accuracy-cost/<scene>/. Run from the repository root on an idle machine:
#   bash docs/accuracy-cost/reproduce.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release
bin=./target/release/mpmice
out=docs/accuracy-cost
# ICE: Sod's shock tube, first- vs second-order advection, L1 density error.
$bin study sod --metric l1_density --resolutions 200,400,800,1600,3200,6400 --vary advection_order=1,2 --threads 1 --out "$out/sod"
# ICE: a smooth volume-fraction bump advected once around a periodic box.
$bin study advect --metric l1_error_vol_frac --resolutions 32,64,128,256,512 --vary advection_order=1,2 --threads 1 --out "$out/advect"
# MPM: the 1D vibrating bar, linear vs uGIMP shape functions, velocity error.
$bin study vibrating-bar --metric velocity_error --resolutions 16,32,64,128,256 --vary shape_function=linear,gimp --threads 1 --out "$out/vibrating-bar"
# MPM–ICE: the paper's cylinder, uGIMP vs linear shape functions, E_Σ against Lamé (2 threads).
$bin study cylinder --metric stress_error --resolutions 24,48,96 --vary shape_function=gimp,linear --threads 2 --out "$out/cylinder"
