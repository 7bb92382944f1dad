#!/usr/bin/env bash
# Reproduce experiments/beacon_rate (resumable: rerun to continue), then copy the README's figures.
set -euo pipefail
cd "$(dirname "$0")"
cosim sweep sweep.toml --out out/sweep --quiet || echo "some runs failed (see out/sweep/results.csv)"
mkdir -p figures
for m in estimate_error_median convergence_time_s spacing_error_median outage_estimate_error; do
  cp "out/sweep/figures/${m}__vs__radio.beacon_hz.png" "figures/$m.png"
done
