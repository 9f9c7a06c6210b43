"""Figures of the simulated experiment (Section V): Figs. 6-14 equivalents and the study's comparisons.

Each function draws on a :class:`matplotlib.figure.Figure` of its own and
saves a PNG into the given folder; pyplot and the user's backend are never
touched. Units on the axes are the paper's (ms, mm, um).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..control.metrics import end_effector_path
from ..control.study import CaseResult, summarize_effects
from ..experiment import PAPER_EXPERIMENT
from ..parameters import Parameters

__all__: list[str] = []

_MS, _MM, _UM = 1e3, 1e3, 1e6


def _protocol_figures(case: CaseResult, params: Parameters, folder: Path) -> dict[str, Path]:
    """Figs. 6-14 equivalents of one case, as PNG files in ``folder``; returns ``{name: path}``."""
    r = case.result
    folder.mkdir(parents=True, exist_ok=True)
    t = r.t * _MS
    T_end = r.trajectory.duration * _MS
    q, qd, q_des, qd_des = r.q[0], r.v[0], r.q_des, r.v_des
    G, G_d = end_effector_path(q, params), end_effector_path(q_des, params)
    band = PAPER_EXPERIMENT.accuracy_band
    out: dict[str, Path] = {}

    def save(fig, name, title):
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        path = folder / f"{name}.png"
        fig.savefig(path, dpi=110)
        out[name] = path

    for fig_no, axis, label in ((6, 0, "d_1"), (8, 1, "d_3")):
        fig = Figure(figsize=(6, 3.4))
        ax = fig.subplots()
        ax.plot(t, q_des[:, axis] * _MM, "--", label="5th-order profile")
        ax.plot(t, q[:, axis] * _MM, label="simulated")
        ax.set(xlabel="time [ms]", ylabel=f"${label}$ [mm]")
        ax.axvline(T_end, color="k", ls=":", lw=0.8)
        ax.legend()
        save(
            fig,
            f"fig{fig_no:02d}_{label.replace('_', '')}_position",
            f"Fig. {fig_no}: position tracking of ${label}$",
        )
        fig = Figure(figsize=(6, 3.4))
        ax = fig.subplots()
        ax.plot(t, qd_des[:, axis] * _MM, "--", label="5th-order profile")
        ax.plot(t, qd[:, axis] * _MM, label="simulated")
        ax.set(xlabel="time [ms]", ylabel=f"$\\dot {label}$ [mm/s]")
        ax.axvline(T_end, color="k", ls=":", lw=0.8)
        ax.legend()
        save(
            fig,
            f"fig{fig_no + 1:02d}_{label.replace('_', '')}_velocity",
            f"Fig. {fig_no + 1}: velocity tracking of ${label}$",
        )

    fig = Figure(figsize=(6, 3.4))
    ax = fig.subplots()
    ax.plot(t, (q_des[:, 0] - q[:, 0]) * _UM, label="$d_1$")
    ax.plot(t, (q_des[:, 1] - q[:, 1]) * _UM, label="$d_3$")
    ax.plot(r.t_control * _MS, r.error[0, :, 0] * _UM, ".", ms=2, alpha=0.5, label="$d_1$ (encoder)")
    ax.set(xlabel="time [ms]", ylabel="joint error [um]")
    ax.axvline(T_end, color="k", ls=":", lw=0.8)
    ax.legend(fontsize=8)
    save(fig, "fig10_joint_errors", "Fig. 10: position errors of $d_1$ and $d_3$ (joint space)")

    fig = Figure(figsize=(8, 3.4))
    axs = fig.subplots(1, 2)
    for a, (i, name) in zip(axs, enumerate("XY")):
        a.plot(t, G_d[:, i] * _MM, "--", label="desired")
        a.plot(t, G[:, i] * _MM, label="simulated")
        a.set(xlabel="time [ms]", ylabel=f"{name} [mm]")
        a.axvline(T_end, color="k", ls=":", lw=0.8)
        a.legend(fontsize=8)
    save(fig, "fig11_cartesian_position", "Fig. 11: end-effector position (forward kinematics, eq. (1))")

    fig = Figure(figsize=(6, 3.4))
    ax = fig.subplots()
    ax.plot(t, (G[:, 0] - G_d[:, 0]) * _UM, label="X")
    ax.plot(t, (G[:, 1] - G_d[:, 1]) * _UM, label="Y")
    ax.axhspan(-band * _UM, band * _UM, color="g", alpha=0.1, label="+-10 um")
    ax.axvline(T_end, color="k", ls=":", lw=0.8)
    ax.set(xlabel="time [ms]", ylabel="end-effector error [um]")
    ax.legend(fontsize=8)
    save(fig, "fig12_cartesian_errors", "Fig. 12: end-effector error in X and Y")

    for fig_no, i, name in ((13, 0, "X"), (14, 1, "Y")):
        fig = Figure(figsize=(6, 3.4))
        ax = fig.subplots()
        _settling_axes(ax, case, params, i)
        save(
            fig,
            f"fig{fig_no}_settling_{name.lower()}",
            f"Fig. {fig_no}: {name} position over the settling interval",
        )
    return out


def _settling_axes(ax, case: CaseResult, params: Parameters, i: int) -> None:
    """Figs. 13-14 style: G's coordinate ``i`` from 10 ms before the end of the profile, the band, both lines."""
    r = case.result
    t = r.t * _MS
    T_end = r.trajectory.duration * _MS
    band = PAPER_EXPERIMENT.accuracy_band
    G = end_effector_path(r.q[0], params)
    goal = end_effector_path(r.trajectory.q1, params)
    window = r.t >= r.trajectory.duration - 10e-3
    ax.plot(t[window], G[window, i] * _MM, label="simulated")
    ax.axhspan((goal[i] - band) * _MM, (goal[i] + band) * _MM, color="g", alpha=0.15, label="goal +-10 um")
    ax.axvline(T_end, color="k", ls=":", lw=1.0, label=f"end of profile ({T_end:g} ms)")
    metrics = case.metrics
    assert metrics is not None  # drawn for cases that ran to the end (ok): those have their metrics
    ts = metrics.settling_time[i]
    if math.isfinite(ts):
        ax.axvline(T_end + ts * _MS, color="k", lw=1.0, label=f"settled (+{ts * _MS:.1f} ms)")
    after = r.t >= r.trajectory.duration
    half = max(3 * band, 1.2 * float(np.max(np.abs(G[after, i] - goal[i]))))
    ax.set_ylim((goal[i] - half) * _MM, (goal[i] + half) * _MM)
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.set(xlabel="time [ms]", ylabel=f"{'XY'[i]} [mm]")
    ax.legend(fontsize=7)


def _slowest_settling_figure(
    cases: Sequence[CaseResult], params: Parameters, folder: Path
) -> tuple[Path, CaseResult] | None:
    """Figs. 13-14 of the case with the longest finite settling time (the study's most telling window)."""
    slowest = [
        (max(c.metrics.settling_time), c) for c in cases if c.ok and c.metrics is not None
    ]  # a case that ran to the end (ok) has its metrics
    finite = [(ts, c) for ts, c in slowest if math.isfinite(ts) and ts > 0]
    if not finite:
        return None
    _, case = max(finite, key=lambda ts_case: ts_case[0])  # the first of equals, as max does
    fig = Figure(figsize=(10, 3.6))
    axs = fig.subplots(1, 2)
    for i, ax in enumerate(axs):
        _settling_axes(ax, case, params, i)
    fig.suptitle(
        f"Slowest settling in the study: {case.model_short}, {case.effects}, wn = {case.wn_hz:g} Hz",
        fontsize=10,
    )
    fig.tight_layout()
    path = folder / "slowest_settling.png"
    fig.savefig(path, dpi=110)
    return path, case


def _models_figure(cases: Sequence[CaseResult], params: Parameters, folder: Path) -> Path | None:
    """End-effector error of every case that ran, one line per controller model (symlog scale); PNG."""
    ok = [c for c in cases if len(c.result.t) > 1]
    if not ok:
        return None
    fig = Figure(figsize=(9, 3.6))
    axs = fig.subplots(1, 2, sharex=True)
    for c in ok:
        r = c.result
        err = end_effector_path(r.q[0], params) - end_effector_path(r.q_des, params)
        for i, a in enumerate(axs):
            tag = "" if c.ok else " (FAILED)"
            a.plot(r.t * _MS, err[:, i] * _UM, label=f"{c.model_short} [{c.effects}]{tag}", lw=1)
    band = PAPER_EXPERIMENT.accuracy_band * _UM
    for i, a in enumerate(axs):
        a.axhspan(-band, band, color="g", alpha=0.1)
        a.axvline(ok[0].result.trajectory.duration * _MS, color="k", ls=":", lw=0.8)  # end of the move
        a.set(xlabel="time [ms]", ylabel=f"{'XY'[i]} error [um]")
        a.set_yscale("symlog", linthresh=1.0)
    axs[0].legend(fontsize=6)
    fig.suptitle("End-effector error with each controller model (symlog scale)", fontsize=10)
    fig.tight_layout()
    path = folder / "models_cartesian_errors.png"
    fig.savefig(path, dpi=110)
    return path


def _effects_figure(cases: Sequence[CaseResult], folder: Path) -> Path | None:
    """Settling time and end-point accuracy (worse axis) per non-ideality and wn, as bars; PNG."""
    table = summarize_effects(cases)
    if not table:
        return None
    wns = sorted({k[0] for k in table})
    effects = list(dict.fromkeys(k[1] for k in table))
    fig = Figure(figsize=(10, 3.8))
    axs = fig.subplots(1, 2)
    width = 0.8 / len(wns)
    x = np.arange(len(effects))
    first = cases[0].result  # the table has a row, so there are cases
    horizon_ms = (first.t[-1] - first.trajectory.duration) * _MS
    for j, wn in enumerate(wns):
        ts = [table.get((wn, e), {}).get("settling_time", math.nan) for e in effects]
        acc = [table.get((wn, e), {}).get("accuracy", math.nan) for e in effects]
        ts_plot = [(horizon_ms if math.isinf(v) else v * _MS) for v in ts]
        acc_plot = [(np.nan if math.isinf(v) else v * _UM) for v in acc]
        axs[0].bar(x + j * width, ts_plot, width, label=f"wn = {wn:g} Hz")
        axs[1].bar(x + j * width, acc_plot, width, label=f"wn = {wn:g} Hz")
    for a in axs:
        a.set_xticks(x + 0.4 - width / 2, effects, rotation=30, fontsize=8)
        a.legend(fontsize=8)
    axs[0].set(ylabel="settling time, worse axis [ms]")
    axs[0].axhline(horizon_ms, color="r", ls=":", lw=0.8)
    axs[0].text(0, horizon_ms, " not settled in the record", color="r", fontsize=7, va="bottom")
    axs[1].axhline(PAPER_EXPERIMENT.accuracy_band * _UM, color="g", ls=":", lw=0.8)
    axs[1].set(ylabel="end-point accuracy, worse axis [um]", yscale="log")
    fig.suptitle("Which non-idealities dominate settling and accuracy", fontsize=10)
    fig.tight_layout()
    path = folder / "effects_settling.png"
    fig.savefig(path, dpi=110)
    return path


_LOOP_EFFECT_OF_CASE = {"quantisation": "ideal"}
"""Study effect -> linear-loop effect: quantisation is not in a linear model, the rest keep their names."""


def _matching_loop_case(case: CaseResult, loop_cases):
    """The linearised-loop case of the same controller model, gains (wn, zeta = 1) and effect, or None."""
    effect = _LOOP_EFFECT_OF_CASE.get(case.effects, case.effects)
    for lc in loop_cases:
        if (
            lc.model == case.model_label
            and lc.effect == effect
            and abs(lc.wn_hz - case.wn_hz) < 1e-6
            and abs(lc.zeta - 1.0) < 1e-9
        ):
            return lc
    return None


def _linear_loop_figure(loop_cases, cases: Sequence[CaseResult], folder: Path) -> Path | None:
    """Spectral radius of ``Phi_k`` along the move per effect, and predicted vs simulated joint errors; PNG.

    Left: the first controller model at the default gains, one line per effect, the
    perfect-model loop of :mod:`ppm_pin.control.gains` dashed. Right: the d1 error the
    linearised loop predicts beside the simulated one, for the study's cases that have a match.
    """
    if not loop_cases:
        return None
    first = loop_cases[0]
    mine = [lc for lc in loop_cases if lc.model == first.model and lc.gains == first.gains]
    fig = Figure(figsize=(10, 3.8))
    axs = fig.subplots(1, 2)
    colour = {e: f"C{i}" for i, e in enumerate(dict.fromkeys(lc.effect for lc in loop_cases))}
    for lc in mine:
        line_colour = colour[lc.effect]
        axs[0].plot(lc.loop.t * _MS, lc.loop.spectral_radius(), lw=1, label=lc.effect, color=line_colour)
        axs[0].axhline(lc.lti_rho, color=line_colour, ls="--", lw=0.6)
    axs[0].set(
        xlabel="time [ms]",
        ylabel="spectral radius of Phi_k [-]",
        title=f"{first.gains}, {first.model_short} (dashed: gains.py)",
    )
    axs[0].title.set_fontsize(8)
    axs[0].legend(fontsize=7)
    drawn = 0
    for c in cases:
        if c.group != "effects" or c.effects not in ("mass+10%", "delay", "delay+lag"):
            continue
        lc = _matching_loop_case(c, loop_cases)
        if lc is None or not lc.stable:
            continue
        pred = lc.loop.predict()
        axs[1].plot(
            c.result.t_control * _MS,
            c.result.error[0, :, 0] * _UM,
            lw=1.2,
            label=f"{c.effects}: simulated",
            color=colour.get(lc.effect),
        )
        axs[1].plot(pred.t * _MS, pred.error[:, 0] * _UM, ls=":", lw=1.5, color="k")
        drawn += 1
    if drawn:
        axs[1].plot([], [], ls=":", color="k", label="linearised loop")
    axs[1].set(xlabel="time [ms]", ylabel="d1 tracking error [um]", title="predicted (dotted) vs simulated")
    axs[1].title.set_fontsize(8)
    axs[1].legend(fontsize=7)
    fig.suptitle("The sampled loop of eq. (18) linearised along the move", fontsize=10)
    fig.tight_layout()
    path = folder / "linearised_loop.png"
    fig.savefig(path, dpi=110)
    return path
