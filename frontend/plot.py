"""PNG plots of a board run (`python -m emulator run --plot`): matplotlib is an optional extra.

    require_matplotlib()          # PlotError with an install hint when it is missing
    plot_run(series, out_dir)     # attitude.png, error.png, budget.png; returns their paths

`series` is what the run gives to draw (frontend.board_run.plot_series): plain arrays, so this
module needs nothing of the run's code.

attitude.png: roll, pitch, yaw of the frames against the trace's truth; error.png: estimate -
truth (yaw wrapped to +-180 deg); budget.png: cycles of every tick against the 10 ms budget.
The figures use the non-interactive Agg backend and fixed metadata, so no display is needed.
"""
from __future__ import annotations

from pathlib import Path

INSTALL_HINT = ("--plot needs matplotlib, the project's optional `plot` extra: "
                ".venv/bin/python -m pip install -e '.[plot]'")
#: figure size (inches) and resolution of every PNG
FIGSIZE = (10, 6)
DPI = 100


class PlotError(Exception):
    """matplotlib is missing (or cannot draw); the message says how to install it."""


def require_matplotlib():
    try:
        import matplotlib
    except ImportError:
        raise PlotError(INSTALL_HINT) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_run(series: dict, out: Path) -> list[Path]:
    """series: t (s, each frame's measurement time), est (roll/pitch/yaw of the frames, deg),
    truth (true_roll/... at t, or None), error (roll/pitch/yaw estimate - truth, or None),
    tick_start (H1 cycles), tick_cycles, clock_hz, budget_cycles."""
    import numpy as np

    plt = require_matplotlib()
    out = Path(out)
    t, est, truth = series["t"], series["est"], series["truth"]
    meta = {"Software": "c31-imu frontend.plot"}
    paths = []

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=FIGSIZE)
    for ax, axis in zip(axes, ("roll", "pitch", "yaw")):
        ax.plot(t, est[axis], label="board", lw=1)
        if truth is not None:
            ax.plot(t, truth[f"true_{axis}"], label="truth", lw=1)
        ax.set_ylabel(f"{axis} (deg)")
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    paths.append(_save(fig, out / "attitude.png", meta, plt))

    fig, ax = plt.subplots(figsize=FIGSIZE)
    if truth is not None:
        for axis in ("roll", "pitch", "yaw"):
            ax.plot(t, series["error"][axis], label=axis, lw=1)
        ax.legend(loc="upper right")
    else:
        ax.set_title("the trace has no attitude truth")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("estimate - truth (deg)")
    fig.tight_layout()
    paths.append(_save(fig, out / "error.png", meta, plt))

    fig, ax = plt.subplots(figsize=FIGSIZE)
    clock = series["clock_hz"]
    budget = series["budget_cycles"]
    starts = np.asarray(series["tick_start"], dtype=np.float64)
    cycles = np.asarray(series["tick_cycles"], dtype=np.float64)
    ax.plot(starts / clock, 100.0 * cycles / budget, lw=0.8, label="cycles per tick")
    worst = int(cycles.max()) if len(cycles) else 0
    # the budget line when the ticks come near it, else a scale that shows the ticks themselves
    top = 100.0 if worst > budget / 2 else max(1.0, 150.0 * worst / budget)
    if top >= 100.0:
        ax.axhline(100.0, color="red", label="10 ms budget")
    ax.set_ylim(0, top * 1.05)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"% of the 10 ms budget ({budget:,} H1 cycles)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    paths.append(_save(fig, out / "budget.png", meta, plt))
    return paths


def _save(fig, path: Path, meta, plt) -> Path:
    fig.savefig(path, dpi=DPI, metadata=meta)
    plt.close(fig)
    return path
