#!/bin/bash
# MuJoCo env ÷ raw with the backend's C step/contact reads (EADEX_MJ_NATIVE=1) and its numpy path
# (EADEX_MJ_NATIVE=0), alternated A B A B in one hour on the 2-core VM, compile_step='aot'.
# Run from the repository root: bash results/throughput/native_798bc09/run.sh
set -e
out=results/throughput/native_798bc09
for round in 1 2; do
  for nat in 1 0; do
    EADEX_MJ_NATIVE=$nat .venv/bin/python benchmarks/throughput.py --quick --backends mujoco --compile-step aot \
      --out $out/native${nat}_round${round} > $out/native${nat}_round${round}.log 2>&1
  done
done
