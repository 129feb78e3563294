"""The evaluation's figures (PNG): trajectories over the barrier's zero level set (Fig. 4a/c),
tracking along the evaluation path (Fig. 4d), escape rates with Wilson 95 % intervals (Fig. 5a).

The zero level set is drawn on the plane of the first two barrier dimensions (d_e, θ_e) with
any other barrier dimension at the reference (the target speed): a slice, said in the title.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from abfcert.learn.evaluate import Run, Setup
from abfcert.schema.evaluation import Evaluation

COLOURS = {"neural": "#1f5fbf", "stanley": "#c0392b", "stanley_noff": "#e67e22", "mpc": "#2e8b57"}


def _plt():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _slice(s: Setup, m: int = 161) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    inst = s.instance
    d = np.linspace(inst.lo[0], inst.hi[0], m)
    th = np.linspace(inst.lo[1], inst.hi[1], m)
    dd, tt = np.meshgrid(d, th)
    x = np.zeros((dd.size, inst.n_states))
    x[:, inst.speed_column] = inst.target_speed
    x[:, 0], x[:, 1] = dd.ravel(), tt.ravel()
    return dd, tt, s.barrier(x).reshape(dd.shape)


def trajectories(s: Setup, ev: Evaluation, run: Run, out: Path) -> Path:
    plt = _plt()
    names = list(run.trajectories)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.8), squeeze=False)
    dd, tt, bb = _slice(s)
    u = s.instance.unsafe_d
    for ax, name in zip(axes[0], names, strict=True):
        ax.contourf(dd, tt, bb, levels=[0, np.inf], colors=["#dbe8f7"])
        ax.contour(dd, tt, bb, levels=[0], colors=["#1f5fbf"], linewidths=1.5)
        ax.axvspan(u, s.instance.hi[0], color="#f5c6c6")
        ax.axvspan(s.instance.lo[0], -u, color="#f5c6c6")
        xs, alive = run.trajectories[name], run.alive[name]
        for j in range(xs.shape[1]):
            last = int(alive[:, j].sum())
            seg = xs[: last + 1, j]
            ax.plot(seg[:, 0], seg[:, 1], color=COLOURS.get(name, "k"), lw=0.8)
            ax.plot(seg[0, 0], seg[0, 1], "o", ms=2.5, color="k")
        esc = next(sc for sc in _result(ev, name).scenarios if sc.kappa == "worst").escaped
        ax.set_title(f"{name}: {100 * esc.share:.1f} % escape (worst κ)", fontsize=9)
        ax.set_xlabel("d_e (m)")
        ax.set_ylabel("θ_e (rad)")
        ax.set_xlim(s.instance.lo[0], s.instance.hi[0])
        ax.set_ylim(s.instance.lo[1], s.instance.hi[1])
    fig.suptitle(
        f"{ev.candidate_name}: trajectories over B = 0 (blue; slice at the target speed)",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, out / "trajectories.png")


def tracking(s: Setup, ev: Evaluation, run: Run, out: Path) -> Path:
    plt = _plt()
    inst = s.instance
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True)
    for name, x in run.tracks.items():
        t = np.arange(x.shape[0]) * inst.dt
        c = COLOURS.get(name, "k")
        axes[0].plot(t, x[:, 0], color=c, lw=1, label=name)
        axes[1].plot(t, x[:, 1], color=c, lw=1)
        axes[2].plot(t, x[:, inst.speed_column] - inst.target_speed, color=c, lw=1)
    for ax, lab in zip(axes, ("d_e (m)", "θ_e (rad)", "v − v* (m/s)"), strict=True):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(fontsize=8, ncol=4)
    axes[0].set_title("tracking on the fixed evaluation path", fontsize=10)
    fig.tight_layout()
    return _save(fig, out / "tracking.png")


def escape_bars(ev: Evaluation, out: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    names = [c.name for c in ev.controllers]
    width = 0.38
    for j, mode in enumerate(("random", "worst")):
        shares, lo, hi = [], [], []
        for c in ev.controllers:
            r = next(sc for sc in c.scenarios if sc.kappa == mode).escaped
            shares.append(100 * r.share)
            lo.append(100 * max(0.0, r.share - r.ci_low))
            hi.append(100 * max(0.0, r.ci_high - r.share))
        xpos = np.arange(len(names)) + (j - 0.5) * width
        ax.bar(
            xpos,
            shares,
            width,
            yerr=[lo, hi],
            capsize=3,
            label=f"{mode} κ",
            color=["#7fa7dc", "#1f5fbf"][j],
        )
    ax.set_xticks(np.arange(len(names)), names)
    ax.set_ylabel("escaped {B ≥ 0} (%)")
    ax.set_title(
        f"escape rate from {ev.n_trajectories} states inside B ≥ 0, {ev.seconds:g} s (Wilson 95 %)",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out / "escape_rates.png")


def _result(ev: Evaluation, name: str):  # type: ignore[no-untyped-def]
    return next(c for c in ev.controllers if c.name == name)


def _save(fig, path: Path) -> Path:  # type: ignore[no-untyped-def]
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_all(s: Setup, ev: Evaluation, run: Run, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    return [trajectories(s, ev, run, out), tracking(s, ev, run, out), escape_bars(ev, out)]
