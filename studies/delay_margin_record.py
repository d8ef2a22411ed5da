"""Write a delay study's analytical critical delays into its directory (CRITICAL_DELAY_FILE).

    python -m logbalance.studies.delay_margin_record SPEC DIR [--max-delay SECONDS]

The loop is the study's body and controller (the same for every scenario: a
delay study sweeps the ``[sensorimotor]`` table only), linearized at the
equilibrium in Case 1 (``analysis.closed_loop_stability.linear_loop``); the
critical total delay is searched up to ``--max-delay`` (default: the study's
largest total delay, at least 0.2 s), without compensation and with the state
predictor on the plant's own linearization (``analysis.delay_margin``). Reports
read the file (``systems.sensorimotor.critical_delay_record``); they never compute it.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

from logbalance.analysis.closed_loop_stability import linear_loop
from logbalance.analysis.delay_margin import critical_delay
from logbalance.plants.validation import InputError
from logbalance.results.atomic import atomic_output
from logbalance.studies.spec import load_spec
from logbalance.systems.sensorimotor.critical_delay_record import CRITICAL_DELAY_FILE, CriticalDelays


def critical_delays(spec_path: str | Path, max_delay: float | None = None) -> CriticalDelays:
    """The critical delays of the study's loop; InputError if its scenarios differ in body or controller.

    Parameters
    ----------
    spec_path : str or Path
        The study spec.
    max_delay : float or None
        The largest total delay searched [s]; None: the study's largest, at least 0.2 s.
    """
    spec = load_spec(spec_path)
    sets = {}
    for index in range(spec.n_scenarios):
        values = spec.values(index)
        key = spec.parameter_set_key(values)
        if key not in sets:
            sets[key] = spec.parameter_set(values)
    loops = {(p.body, p.controller) for p in sets.values()}
    if len(loops) != 1:
        raise InputError(f"{spec.source}: the scenarios differ in [body] or [controller]: one loop per study")
    body, controller = loops.pop()
    h = controller.control_period
    largest = 0.2
    for p in sets.values():
        sm = getattr(p, "sensorimotor", None)
        if sm is not None:
            sensory, motor = sm.delay_steps(h)
            largest = max(largest, (int(sensory.max()) + int(motor.max())) * h)
    top = round((largest if max_delay is None else max_delay) / h)
    loop = linear_loop(body, controller)
    return CriticalDelays(
        period=h,
        max_periods=top,
        uncompensated=critical_delay(loop, max_periods=top),
        predictor=critical_delay(loop, max_periods=top, predictor_model=(loop.phi, loop.gamma)),
    )


def write_critical_delays(record: CriticalDelays, study_dir: str | Path) -> Path:
    """Write ``record`` as DIR/CRITICAL_DELAY_FILE (atomically); return the path.

    Parameters
    ----------
    record : CriticalDelays
        The critical delays.
    study_dir : str or Path
        The study directory (must exist).
    """
    directory = Path(study_dir)
    if not directory.is_dir():
        raise InputError(f"{directory}: not a study directory")
    path = directory / CRITICAL_DELAY_FILE
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(record.as_dict(), indent=2) + "\n", encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """The command line of the module docstring.

    Parameters
    ----------
    argv : sequence of str or None
        The arguments; None: sys.argv[1:].
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec")
    parser.add_argument("dir")
    parser.add_argument("--max-delay", type=float, default=None, help="largest total delay searched [s]")
    args = parser.parse_args(argv)
    path = write_critical_delays(critical_delays(args.spec, args.max_delay), args.dir)
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
