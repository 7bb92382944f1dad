#!/usr/bin/env bash
# Reproduce experiments/estimators (resumable: rerun to continue), then copy the README's figures.
set -euo pipefail
cd "$(dirname "$0")"
cosim sweep sweep.toml --out out/sweep --quiet || echo "some runs failed (see out/sweep/results.csv)"
mkdir -p figures
for m in outage_estimate_error estimate_error_median spacing_error_median; do
  cp "out/sweep/figures/${m}__vs__estimator.kind.png" "figures/$m.png"
done
