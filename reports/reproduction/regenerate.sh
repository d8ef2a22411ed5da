#!/usr/bin/env bash
# Regenerate the committed reproduction reports: the paper's studies, their
# human-limit, friction and muscle counterparts, run and reported.
#   bash reports/reproduction/regenerate.sh                 # the simulation studies (about 10 min on 2 cores)
#   RECOVERABLE=1 bash reports/reproduction/regenerate.sh   # and the recoverable sets (about 1.5 h on 2 cores)
#   TWIN=1 bash reports/reproduction/regenerate.sh          # and the MultibodyPlant twin's cross-checks (about 1 h)
# tests/test_reproduction.py (slow) checks that a rerun gives the same numbers.
set -euo pipefail
cd "$(dirname "$0")/../.."
here="reports/reproduction"

run() {  # run STUDY [report options...]
    local study="$1"
    shift
    logbalance run "studies/$study.toml" --out "$here/$study" --force --quiet
    rm -rf "$here/$study/figures"  # a figure of an earlier run's scenario would linger
    logbalance report "$here/$study" "$@"
    rm -rf "$here/$study/chunks" "$here/$study/trajectories"  # the resumable run's pieces
}

for study in recoverable_set recoverable_set_mu recoverable_set_muscles; do
    if [[ "${RECOVERABLE:-0}" == 1 || ! -f "$here/$study/results.parquet" ]]; then
        # results.parquet and solves.parquet hold every chunk's rows and solves.
        logbalance run "studies/$study.toml" --out "$here/$study" --force --quiet
        logbalance report "$here/$study"
        rm -rf "$here/$study/chunks"
    fi
done
run paper_ic_sweep --recoverable "$here/recoverable_set"
run paper_kicks
run paper_kicks_falsification  # reads paper_kicks' results
run paper_ic_sweep_human --recoverable "$here/recoverable_set"
run paper_kicks_human
run paper_ic_sweep_mu --recoverable "$here/recoverable_set" --recoverable "$here/recoverable_set_mu"
run paper_kicks_mu
run muscle_case1 --recoverable "$here/recoverable_set_muscles"
run muscle_kicks
python -m logbalance.studies.muscle_comparison --usage studies/muscle_kicks.toml --out "$here/muscle_kicks"
python -m logbalance.studies.muscle_comparison --com-x 0.01 --out "$here/muscle_case1/figures"
python -m logbalance.reports.muscle_figure "$here/muscle_case1/figures/muscle.parquet" \
    "$here/muscle_case1/figures/torque.parquet" --out "$here/muscle_case1/figures/muscle_figure"
python -m logbalance.studies.case1_certificate --out "$here/case1_certificate"
# The nervous system in the loop: the critical delays go into the study directory before its report.
for study in delay_paper_kicks200_compensated delay_paper_kicks200_uncompensated noise_tune_kalman noise_tune_plain; do
    logbalance run "studies/$study.toml" --out "$here/$study" --force --quiet
    python -m logbalance.studies.delay_margin_record "studies/$study.toml" "$here/$study"
    rm -rf "$here/$study/figures"
    logbalance report "$here/$study"
    rm -rf "$here/$study/chunks" "$here/$study/trajectories"
done
if [[ "${TWIN:-0}" == 1 ]]; then
    # The twin against the reduced model: ci_kicks' draws and the IC sweep's 1 mm grid.
    run twin_ci_kicks
    run twin_ic_sweep
    run twin_ic_sweep_reduced
    logbalance run studies/ci_kicks.toml --out "$here/twin_ci_kicks/reduced" --force --quiet
    (cd "$here" && logbalance compare-plants twin_ci_kicks/reduced twin_ci_kicks --out twin_ci_kicks/crosscheck.md)
    rm -rf "$here/twin_ci_kicks/reduced"
    (cd "$here" && logbalance compare-plants twin_ic_sweep_reduced twin_ic_sweep --out twin_ic_sweep/crosscheck.md)
fi
