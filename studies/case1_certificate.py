"""Compute Case 1's region-of-attraction certificate, check it by simulation, and write it to a directory.

    python -m logbalance.studies.case1_certificate --out reports/reproduction/case1_certificate

writes, each file atomically (``results.atomic.atomic_output``):

- ``certificate.json``: V's matrix and transform, rho, the decay rate, what the certificate
  covers, the hold's bounds, every limit's certified margin, the levels tried, solver and time,
  the Drake version; for the sampled-data attempt (the hold) and the continuous-time one;
- ``check.parquet``: one row per sampled state (``analysis.roa_check``);
- ``figures/slice.png``: the certified set's slice in (COM_x, COM_x') for the rigid-lean
  family with a rigid-lean rate, beside the IC sweep's empirical basin;
- ``report.md``: the numbers.

Not a study kind of the harness: a certificate is one computation, not scenarios in chunks.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from logbalance.analysis.roa_certificate import Certificate, certify_case1
from logbalance.analysis.roa_check import CheckParams, check_certificate
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.results.atomic import atomic_output

#: The IC sweep whose empirical basin the figure shows.
IC_SWEEP = (
    Path(__file__).resolve().parent.parent / "reports" / "reproduction" / "paper_ic_sweep" / "results.parquet"
)
#: Box radius (in sqrt(V)) and Taylor degree of the certificate written.
RADIUS, DEGREE = 0.002, 3


def lean_extent(cert: Certificate, body: BodyParams = BodyParams()) -> tuple[float, float]:
    """(lo, hi) [m]: the COM_x(0) of the rigid-lean family (at rest, integral 0) inside {V <= rho}.

    Bisection from COM_x = 0 outward on each side, to 1e-12 m.

    Parameters
    ----------
    cert : Certificate
        The certificate.
    body : BodyParams
        The body.
    """
    ends = []
    for sign in (-1.0, 1.0):
        lo, hi = 0.0, 0.05 * sign
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            inside = cert.rho > 0 and cert.value(rigid_lean(mid, body)[None])[0] <= cert.rho
            lo, hi = (mid, hi) if inside else (lo, mid)
        ends.append(lo)
    return ends[0], ends[1]


def slice_states(com_x: np.ndarray, com_x_dot: np.ndarray, body: BodyParams = BodyParams()) -> np.ndarray:
    """(n, 6) states: a rigid lean to COM_x with the rigid-lean rate that gives COM_x' [m, m/s].

    Parameters
    ----------
    com_x, com_x_dot : arrays (n,)
        The wanted COM_x [m] and COM_x' [m/s].
    body : BodyParams
        The body.
    """
    out = []
    for c, cd in zip(com_x, com_x_dot, strict=True):
        x = rigid_lean(float(c), body)
        lean_rate = np.array([0.0, 1.0, 1.0])  # alpha' = beta' (the hip angle fixed), foot at rest
        per_unit = dynamics.com(x[:3], lean_rate, body)[2]
        x[3:] = lean_rate * (cd / per_unit)
        out.append(x)
    return np.array(out)


def _certificate_record(cert: Certificate, body: BodyParams) -> dict:
    lo, hi = lean_extent(cert, body)
    return {
        "rho": cert.rho,
        "covers_hold": cert.hold,
        "covers": list(cert.covers),
        "decay_rate_per_s": cert.decay_rate,
        "taylor_degree": cert.degree,
        "limiting": cert.limiting,
        "rigid_lean_com_x_extent_m": [lo, hi],
        "set_extent_physical": dict(
            zip(
                ["theta", "alpha", "beta", "theta_dot", "alpha_dot", "beta_dot", "integral"],
                (np.sqrt(cert.rho) * np.linalg.norm(cert.transform / np.sqrt(cert.P[0, 0]), axis=1)).tolist(),
                strict=True,
            )
        ),
        "zoh": {k: np.asarray(v).tolist() for k, v in asdict(cert.zoh).items()},
        "margins": cert.margins,
        "attempts": [list(a) for a in cert.attempts],
        "solver": cert.solver,
        "solve_time_s": cert.solve_time,
        "P_scaled": cert.P.tolist(),
        "transform": cert.transform.tolist(),
        "equilibrium": cert.equilibrium.tolist(),
    }


def _figure(cert: Certificate, path: Path, body: BodyParams) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = lean_extent(cert, body)
    span = max(abs(lo), abs(hi), 1e-9) * 1.5
    cx, cv = np.meshgrid(np.linspace(-span, span, 121), np.linspace(-12 * span, 12 * span, 121))
    states = slice_states(cx.ravel(), cv.ravel(), body)
    v = cert.value(states, 0.0).reshape(cx.shape) / max(cert.rho, 1e-300)
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.2))
    ax0.contourf(cx * 1e6, cv * 1e6, v <= 1.0, levels=[0.5, 1.5], colors=["tab:green"], alpha=0.5)
    ax0.contour(cx * 1e6, cv * 1e6, v, levels=[1.0], colors="tab:green")
    ax0.set_xlabel("COM_x(0) [um]")
    ax0.set_ylabel("COM_x'(0) [um/s]")
    ax0.set_title("certified slice (continuous-time loop), rigid lean, integral 0")
    sweep = pd.read_parquet(IC_SWEEP)
    x = sweep["initial_COM_x"].to_numpy() * 100
    ax1.scatter(x, sweep["success"].astype(int), s=8, c=np.where(sweep["success"], "tab:blue", "tab:red"))
    ax1.axvspan(
        lo * 100,
        hi * 100,
        color="tab:green",
        alpha=0.6,
        label=f"certified [{lo * 1e6:.1f}, {hi * 1e6:.1f}] um",
    )
    ax1.set_xlabel("COM_x(0) [cm], rigid lean at rest")
    ax1.set_yticks([0, 1], ["not", "valid success"])
    ax1.set_title("paper_ic_sweep: empirical basin (valid success)")
    ax1.legend(loc="center right")
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def write_case1_certificate(
    out: Path, check: CheckParams = CheckParams(), body: BodyParams = BodyParams()
) -> dict:
    """Compute both certificates, check the continuous one by simulation, and write ``out``'s files.

    Parameters
    ----------
    out : Path
        The directory (created).
    check : CheckParams
        The simulation check.
    body : BodyParams
        The body.
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / "figures").mkdir(exist_ok=True)
    start = time.perf_counter()
    # SCS for the hold: it reports infeasibility within seconds where Clarabel takes minutes.
    sampled = certify_case1(
        body=body, radius=RADIUS, degree=DEGREE, hold=True, bisection_steps=6, solver="SCS"
    )
    continuous = certify_case1(body=body, radius=RADIUS, degree=DEGREE, hold=False)
    record = {
        "drake": importlib.metadata.version("drake"),
        "sampled_data": _certificate_record(sampled, body),
        "continuous_time": _certificate_record(continuous, body),
    }
    cert = continuous
    table = check_certificate(cert, check, body=body) if cert.rho > 0 else pd.DataFrame()
    record["check"] = {
        **asdict(check),
        "counterexamples": int(table["counterexample"].sum()) if len(table) else None,
        "fallen": int(table["fallen"].sum()) if len(table) else None,
        "left_case1": int(table["left_case1"].sum()) if len(table) else None,
        "invalid": int((~table["valid"]).sum()) if len(table) else None,
        "not_decayed": int((~table["decayed"]).sum()) if len(table) else None,
        "max_V_end_over_rho": float(table["V_end_over_rho"].max()) if len(table) else None,
    }
    record["total_time_s"] = time.perf_counter() - start
    with atomic_output(out / "certificate.json") as tmp:
        tmp.write_text(json.dumps(record, indent=2, default=float))
    if len(table):
        with atomic_output(out / "check.parquet") as tmp:
            table.to_parquet(tmp)
    _figure(cert, out / "figures" / "slice.png", body)
    with atomic_output(out / "report.md") as tmp:
        tmp.write_text(report_text(record))
    return record


def report_text(record: dict) -> str:
    """The report's markdown from the record ``write_case1_certificate`` writes.

    Parameters
    ----------
    record : dict
        The contents of certificate.json.
    """
    s, c, k = record["sampled_data"], record["continuous_time"], record["check"]
    lines = [
        "# Case 1: a certified region of attraction (issue 21, item 1)",
        "",
        f"Drake {record['drake']}; see docs/roa_certificate.md for the formulation.",
        "",
        "| certificate | covers the 1 kHz hold | rho | rigid-lean COM_x(0) extent | limited by "
        "| solver | time |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in (("sampled-data (hold bounded)", s), ("continuous-time loop", c)):
        lo, hi = r["rigid_lean_com_x_extent_m"]
        lines.append(
            f"| {name} | {'yes' if r['covers_hold'] else 'NO'} | {r['rho']:.3g} | "
            f"[{lo * 1e6:.2f}, {hi * 1e6:.2f}] um | {r['limiting']} | {r['solver']} "
            f"| {r['solve_time_s']:.0f} s |"
        )
    lines += [
        "",
        f"Sampled-data attempt: hold bounds delta = {s['zoh']['delta']:.3g}, eta = {s['zoh']['eta']}; "
        f"levels tried (rho, feasible, status): {s['attempts']}.",
        "",
        f"Check of the continuous-time certificate in the real sampled loop: {k['samples']} states "
        f"drawn uniformly in {{V(x, 0) <= {k['level']} rho}}, {k['horizon']} s each: "
        f"{k['counterexamples']} counterexamples ({k['fallen']} fallen, {k['left_case1']} left Case 1, "
        f"{k['invalid']} invalid, {k['not_decayed']} above the certified decay; "
        f"largest V(T)/rho {k['max_V_end_over_rho']}).",
        "",
        "![slice](figures/slice.png)",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--out DIR [--samples N] [--horizon S]``.

    Parameters
    ----------
    argv : list of str or None
        The arguments; None: sys.argv.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--samples", type=int, default=CheckParams().samples)
    parser.add_argument("--horizon", type=float, default=CheckParams().horizon)
    args = parser.parse_args(argv)
    record = write_case1_certificate(args.out, CheckParams(samples=args.samples, horizon=args.horizon))
    print(report_text(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
