#!/usr/bin/env bash
# Regenerate the committed reproduction report: the paper's two studies, run and reported.
#   bash reports/reproduction/regenerate.sh
# (about 2 + 2 minutes on 2 cores). tests/test_reproduction.py (slow) checks a rerun gives the same numbers.
set -euo pipefail
cd "$(dirname "$0")/../.."
for study in paper_ic_sweep paper_kicks; do
    out="reports/reproduction/$study"
    logbalance run "studies/$study.toml" --out "$out" --force --quiet
    logbalance report "$out"
    rm -rf "$out/chunks" "$out/trajectories"  # the resumable run's pieces; results.parquet holds them all
done
