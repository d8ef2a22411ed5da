"""One trajectory against time in the layout of the paper's Figure 4.

Three stacked panels sharing the time axis [s]: COM_x [m]; the global angles
theta, alpha, beta [rad] with the desired foot angle theta_des dotted red;
the ankle and hip torques tau1, tau2 [N m]. The background shows the case the
controller is in (Case 2 pink, Case 3 green, Case 1 plain), as in the paper.
A reference trajectory, if given, is drawn thin and black on the same axes (the
paper's Figure 5 draws the torque controller so beside the muscle controller).
A fall, if given, is a dashed vertical line labelled with its reason, and the
frozen state after it is greyed out: a fallen instance is held, so its flat
lines are not a posture.

Uses matplotlib's object API (``Figure``, no pyplot), so it needs no display,
keeps no global figure state, and renders with Agg (PNG) and the SVG backend.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from logbalance.reports.figures import save

#: Background colours of the cases, as in the paper's Figure 4 (Case 1 has none).
CASE_COLORS = {2: "#f7c6d9", 3: "#c9ebc9"}
ANGLE_STYLE = {"theta": "tab:blue", "alpha": "tab:orange", "beta": "tab:purple"}
TORQUE_STYLE = {"tau1": "tab:blue", "tau2": "tab:orange"}
LABELS = {
    "theta": r"$\theta$",
    "alpha": r"$\alpha$",
    "beta": r"$\beta$",
    "theta_des": r"$\theta^\mathrm{des}$",
    "tau1": r"$\tau_1$ (ankle)",
    "tau2": r"$\tau_2$ (hip)",
    "COM_x": r"$\mathrm{COM}_x$",
}


def case_spans(t: np.ndarray, case: np.ndarray) -> list[tuple[float, float, int]]:
    """Runs of constant ``case`` over the sample times ``t`` [s] as (t_start, t_end, case).

    A run ends where the next begins.
    """
    t, case = np.asarray(t, float), np.asarray(case)
    if t.size == 0:
        return []
    starts = np.r_[0, np.flatnonzero(np.diff(case)) + 1]
    ends = np.r_[starts[1:], t.size - 1]
    return [(float(t[a]), float(t[b]), int(case[a])) for a, b in zip(starts, ends, strict=True)]


def _shade_cases(axes, df: pd.DataFrame) -> None:
    for t0, t1, case in case_spans(df["t"].to_numpy(), df["case"].to_numpy()):
        if case in CASE_COLORS:
            for ax in axes:
                ax.axvspan(t0, t1, color=CASE_COLORS[case], lw=0, zorder=0)


def _draw(axes, df: pd.DataFrame, reference: bool) -> None:
    ax_com, ax_angle, ax_torque = axes
    t = df["t"].to_numpy()
    # The reference is context, not the subject: thin black lines, one legend entry.
    kw = {"color": "black", "lw": 0.8, "alpha": 0.8} if reference else {"lw": 1.4}
    ref_label = "reference"
    ax_com.plot(t, df["COM_x"], label=ref_label if reference else LABELS["COM_x"], **kw)
    for name, color in ANGLE_STYLE.items():
        ax_angle.plot(t, df[name], label=None if reference else LABELS[name], **({"color": color} | kw))
    if not reference and "theta_des" in df:
        ax_angle.plot(t, df["theta_des"], ":", color="red", lw=1.6, label=LABELS["theta_des"])
    for name, color in TORQUE_STYLE.items():
        ax_torque.plot(t, df[name], label=None if reference else LABELS[name], **({"color": color} | kw))


def _mark_fall(axes, fall: tuple[float, str], t_end: float) -> None:
    t_fall, reason = fall
    for ax in axes:
        ax.axvline(t_fall, color="black", ls="--", lw=1.0, zorder=3)
        ax.axvspan(t_fall, max(t_end, t_fall), color="0.85", alpha=0.7, lw=0, zorder=2.5)
    axes[0].annotate(
        f"fell: {reason.replace('_', ' ')}",
        xy=(t_fall, 1.0),
        xycoords=("data", "axes fraction"),
        xytext=(3, -3),
        textcoords="offset points",
        va="top",
        fontsize="small",
    )


def plot_trajectory(
    df: pd.DataFrame,
    path: str | os.PathLike,
    reference: pd.DataFrame | None = None,
    fall: tuple[float, str] | None = None,
) -> tuple[Path, Path]:
    """Plot COM_x, angles and torques of one trajectory against time; save PNG and SVG.

    Parameters
    ----------
    df : DataFrame
        A trajectory with columns t [s], COM_x [m], theta, alpha, beta [rad],
        theta_des [rad] (optional), tau1, tau2 [N m] and case (1, 2, 3).
        ``attrs["scenario"]``, if present, titles the figure.
    path : path-like
        Where to save; its suffix is replaced by ``.png`` and ``.svg``.
    reference : DataFrame, optional
        Another trajectory with the same columns (``case`` not needed), drawn
        thin and black for comparison.
    fall : (float, str), optional
        Time [s] and reason of the fall (the results' fall_time, fall_reason).

    Returns
    -------
    (Path, Path)
        The PNG and SVG written, each replaced atomically.
    """
    fig = Figure(figsize=(7.0, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    _shade_cases(axes, df)
    if reference is not None:
        _draw(axes, reference, reference=True)
    _draw(axes, df, reference=False)
    if fall is not None and np.isfinite(fall[0]):
        _mark_fall(axes, fall, float(df["t"].iloc[-1]) if len(df) else fall[0])
    ax_com, ax_angle, ax_torque = axes
    ax_com.set_ylabel("COM$_x$ [m]")
    ax_angle.set_ylabel("angle [rad]")
    ax_torque.set_ylabel("torque [N m]")
    ax_torque.set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.margins(x=0)
        ax.legend(loc="upper right", fontsize="small", ncols=4)
    present = sorted(set(np.unique(df["case"])) & set(CASE_COLORS))
    if present:
        patches = [Patch(color=CASE_COLORS[c], label=f"Case {c}") for c in present]
        fig.legend(
            handles=patches, loc="outside upper left", ncols=len(patches), fontsize="small", frameon=False
        )
    if "scenario" in df.attrs:
        fig.suptitle(f"Scenario {df.attrs['scenario']}", fontsize="medium")
    return save(fig, path)
