#!/usr/bin/env bash
# Reproduce experiments/neighbours (resumable: rerun to continue), then copy the README's figures.
set -euo pipefail
cd "$(dirname "$0")"
cosim sweep sweep.toml --out out/sweep --quiet || echo "some runs failed (see out/sweep/results.csv)"
mkdir -p figures
for m in hull_area_final spacing_min spacing_max lambda2_min; do
  cp "out/sweep/figures/${m}__vs__neighbours.rule.png" "figures/$m.png"
done
