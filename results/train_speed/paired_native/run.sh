#!/bin/bash
# PROTOCOL.md here. Run from the repository root.
set -e
out=results/train_speed/paired_native
P="benchmarks/train_speed.py --envs 64 --step compiled --update-threads 0"
for nat in 1 0; do EADEX_MJ_NATIVE=$nat .venv/bin/python $P --iterations 3 --out /tmp/warm_$nat > /dev/null 2>&1; done
for pair in 1 2 3 4; do
  if [ $((pair % 2)) -eq 1 ]; then order="1 0"; else order="0 1"; fi
  for nat in $order; do
    name=$([ $nat -eq 1 ] && echo native || echo numpy)
    EADEX_MJ_NATIVE=$nat .venv/bin/python $P --iterations 11 --out $out/${name}_$pair > $out/${name}_$pair.log 2>&1
  done
done
