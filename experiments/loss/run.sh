#!/usr/bin/env bash
# Reproduce experiments/loss: the sweeps (resumable: rerun to continue), the comparison at equal
# average loss (compare.py), then copy the README's figures.
set -euo pipefail
cd "$(dirname "$0")"
for s in independent burst10 burst100 packets_independent packets_burst100; do
  cosim sweep "$s.toml" --out "out/$s" --quiet || echo "sweep $s: some runs failed (see out/$s/results.csv)"
done
python compare.py --out out
mkdir -p figures
for m in lambda2_min estimate_error_median links_died; do
  cp "out/figures/$m.png" "figures/$m.png"
done
