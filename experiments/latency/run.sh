#!/usr/bin/env bash
# Reproduce experiments/latency: the five sweeps (resumable: rerun to continue), then copy the
# README's figures. About 10 min on two free cores.
set -euo pipefail
cd "$(dirname "$0")"
for s in sweep presets boundary timeout extrapolate; do
  cosim sweep "$s.toml" --out "out/$s" --quiet || echo "sweep $s: some runs failed (see out/$s/results.csv)"
done
mkdir -p figures
cp out/sweep/figures/spacing_median__vs__radio.latency_ms.png figures/sweep_spacing_median.png
cp out/boundary/figures/lambda2_min__vs__radio.latency_ms.png figures/boundary_lambda2_min.png
cp out/boundary/figures/links_final__vs__radio.latency_ms.png figures/boundary_links_final.png
cp out/timeout/figures/spacing_median__vs__radio.latency_ms.png figures/timeout_spacing_median.png
cp out/extrapolate/figures/connected_throughout__heatmap.png figures/extrapolate_connected.png
cp out/extrapolate/figures/lambda2_min__heatmap.png figures/extrapolate_lambda2_min.png
