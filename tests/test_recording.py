"""``logbalance run --record N``: trajectories of the first N stabilized and fallen scenarios."""

from __future__ import annotations

import numpy as np
import pandas as pd

from logbalance.cli import main
from logbalance.results.mcap_log import read_mcap

#: Two leans that fall (at 0.2 s and at once) and two that are held: 1 s, judged on its last 0.5 s, tells
#: them apart as 2 s judged on 1 s do (the same four outcomes), at half the simulated time.
SPEC = """
name = "record_test"
seed = 1
horizon = 1.0
chunk_size = 4
[stabilization]
window = 0.5
[initial]
family = "rigid_lean"
com_x = [0.25, 0.0, 0.3, 0.005]
"""


def test_record_logs_the_first_stabilized_and_fallen_runs_as_they_ran(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    assert main(["run", str(spec), "--out", str(out), "--quiet", "--workers", "1", "--record", "1"]) == 0
    results = pd.read_parquet(out / "results.parquet").set_index("scenario")
    assert list(results["stabilized"]) == [False, True, False, True]
    frames = {int(f.attrs["scenario"]): f for f in read_mcap(out / "trajectories.mcap")}
    assert sorted(frames) == [0, 1]  # the first fallen (0) and the first stabilized (1)
    for i, frame in frames.items():
        last = frame.iloc[-1]
        assert last["t"] == 1.0
        final = [results.loc[i, f"final_{n}"] for n in ("theta", "alpha", "beta")]
        np.testing.assert_array_equal([last["theta"], last["alpha"], last["beta"]], final)
