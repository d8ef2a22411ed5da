#!/usr/bin/env bash
# CI's Python 3.12 lane: the newest Drake (pyproject pins 1.58.0 for Python >= 3.12).
#
#   bash .ci/python312_lane.sh DIR311 [OUT312]
#
# A fresh virtual environment with Python 3.12 (python3.12 on PATH if it runs, else the newest 3.12
# that pyenv holds), the project installed from its own files with its test extras, the default tests, then the
# CI study as .ci/run runs it (run, report, regression gate) into OUT312 (default
# ci-artifacts/ci_kicks_py312). Last, it compares OUT312's results with DIR311's, the same study from
# the Python 3.11 lane (Drake 1.51.1): how many scenarios' outcomes (stabilized, valid, success)
# differ, and the largest differences in the numeric metrics. When DIR311 has no report.md yet (the
# 3.11 lane still running beside this one), it waits for it, up to LANE312_WAIT seconds (default
# 1800). LANE312_TESTS, if set, names the test files to run instead of the whole default suite
# (space-separated; .ci/run sets it to keep CI within its time). The venv lives in a temporary
# directory, removed at exit; with LANE312_VENV set it lives there and is kept, and
#
#   bash .ci/python312_lane.sh --prepare
#
# only makes it (the install, mostly downloads, can then run beside other work). Fails when any
# step fails.
set -euo pipefail
cd "$(dirname "$0")/.."

prepare_only=0
if [[ ${1:-} == --prepare ]]; then
    prepare_only=1
    [[ -n ${LANE312_VENV:-} ]] || { echo "python312_lane: --prepare needs LANE312_VENV" >&2; exit 2; }
elif [[ $# -lt 1 || $# -gt 2 ]]; then
    echo "usage: bash .ci/python312_lane.sh DIR311 [OUT312] | --prepare (with LANE312_VENV)" >&2
    exit 2
fi
dir311=${1:-}
out312=${2:-ci-artifacts/ci_kicks_py312}

python312=$(command -v python3.12 || true)
if [[ -n $python312 ]] && ! "$python312" -c '' 2>/dev/null; then
    python312=""  # a pyenv shim for a version that is installed but not selected
fi
if [[ -z $python312 ]] && command -v pyenv >/dev/null; then
    version=$(pyenv versions --bare | grep -E '^3\.12(\.[0-9]+)?$' | sort -V | tail -n 1 || true)
    if [[ -n $version ]]; then
        python312="$(pyenv root)/versions/$version/bin/python3.12"
    fi
fi
if [[ -z $python312 || ! -x $python312 ]]; then
    echo "python312_lane: no Python 3.12 found (neither python3.12 on PATH nor a 3.12 in pyenv);" \
        "install one, e.g. 'pyenv install 3.12'" >&2
    exit 2
fi
echo "python312_lane: $("$python312" --version) at $python312"

if [[ -n ${LANE312_VENV:-} ]]; then
    venv=$LANE312_VENV
else
    scratch=$(mktemp -d "${TMPDIR:-/tmp}/logbalance-py312.XXXXXX")
    trap 'rm -rf "$scratch"' EXIT
    venv=$scratch/venv
fi
# The dependencies first (they are what takes long), then the project itself, which builds in the
# source tree: so a --prepare running beside another lane's install never builds the project there.
if [[ ! -f $venv/.dependencies ]]; then
    "$python312" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --upgrade pip
    "$venv/bin/python" -c 'import tomllib; t = tomllib.load(open("pyproject.toml", "rb"));
print("\n".join(t["project"]["dependencies"] + t["project"]["optional-dependencies"]["test"]))' \
        >"$venv/requirements.txt"
    "$venv/bin/pip" install --quiet -r "$venv/requirements.txt"
    touch "$venv/.dependencies"
fi
((prepare_only == 0)) || exit 0
# shellcheck disable=SC1091
source "$venv/bin/activate"
pip install --quiet --no-deps --no-build-isolation -e .
python -c 'import importlib.metadata as m; print("python312_lane: drake", m.version("drake"))'
# shellcheck disable=SC2086 # LANE312_TESTS is a list of paths
pytest ${LANE312_TESTS:-}
rm -rf "$out312"
logbalance run studies/ci_kicks.toml --out "$out312" --quiet
logbalance report "$out312"
python -m logbalance.reports.regression_gate "$out312" reports/baselines/ci_kicks.json

waited=0
until [[ -f $dir311/report.md ]]; do
    if ((waited >= ${LANE312_WAIT:-1800})); then
        echo "python312_lane: $dir311/report.md did not appear within ${waited} s" >&2
        exit 1
    fi
    sleep 5
    waited=$((waited + 5))
done

python - "$dir311" "$out312" <<'EOF'
"""Per-scenario differences between two runs of one study (joined on scenario)."""

import sys

import numpy as np
import pandas as pd

from logbalance.results.study_files import load_study

OUTCOMES = ("stabilized", "valid", "success")
a_study, b_study = (load_study(d) for d in sys.argv[1:3])
a, b = (s.results.set_index("scenario").sort_index() for s in (a_study, b_study))
va, vb = (s.manifest["versions"] for s in (a_study, b_study))
print(
    f"compare: A {sys.argv[1]} (Python {va['python']}, Drake {va['drake']}), "
    f"B {sys.argv[2]} (Python {vb['python']}, Drake {vb['drake']})"
)
if not a.index.equals(b.index):
    sys.exit(f"compare: the two runs hold different scenarios ({len(a)} and {len(b)} rows)")
moved = np.zeros(len(a), dtype=bool)
for name in OUTCOMES:
    x, y = (t[name].to_numpy(dtype=object, na_value=None) for t in (a, b))
    differ = np.array([p != q for p, q in zip(x, y, strict=True)], dtype=bool)
    moved |= differ
    print(
        f"  {name}: {int(differ.sum())} of {len(a)} scenarios differ "
        f"(A {int(a[name].sum())}, B {int(b[name].sum())})"
    )
print(f"  any outcome: {int(moved.sum())} of {len(a)} scenarios differ")
numeric = [
    c
    for c in a.columns
    if c != "chunk" and pd.api.types.is_numeric_dtype(a[c]) and not pd.api.types.is_bool_dtype(a[c])
]
steady = (a["stabilized"].fillna(False) & b["stabilized"].fillna(False)).to_numpy(dtype=bool)
for label, keep in (("every scenario", np.ones(len(a), dtype=bool)), ("stabilized in both", steady)):
    rows = []
    for c in numeric:
        x, y = a[c].to_numpy(dtype=float)[keep], b[c].to_numpy(dtype=float)[keep]
        nan_mismatch = int((np.isnan(x) != np.isnan(y)).sum())
        both = ~np.isnan(x) & ~np.isnan(y)
        diff = np.abs(x[both] - y[both])
        worst = float(diff.max()) if diff.size else 0.0
        scale = float(np.abs(x[both]).max()) if diff.size else 0.0
        worst_rel = worst / scale if scale > 0 else worst
        rows.append((worst_rel, worst, c, int((diff > 0).sum()), nan_mismatch))
    equal = sum(1 for _, worst, _, _, nan in rows if worst == 0.0 and nan == 0)
    print(
        f"  numeric metrics, {label} ({int(keep.sum())} scenarios): {equal} of {len(rows)} columns "
        "equal bit for bit; largest differences, relative to the column's largest |A|:"
    )
    for worst_rel, worst, c, n, nan in sorted(rows, reverse=True)[:6]:
        print(
            f"    {c}: relative {worst_rel:.3g}, absolute {worst:.3g} "
            f"({n} scenarios differ, {nan} NaN in one only)"
        )
EOF
