"""Matplotlib plots (the ``viz`` extra); headless (Agg), written atomically."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from explorl.core.errors import ExplorlError
from explorl.core.fileio import atomic_write_bytes


def _pyplot():  # type: ignore[no-untyped-def]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - only without the extra
        raise ExplorlError("plots need matplotlib: pip install 'explorl[viz]'") from exc
    return plt


def save_figure(fig: object, path: str | Path) -> Path:
    """``fig`` as a PNG at ``path`` (110 dpi, tight), written atomically; the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")  # type: ignore[attr-defined]
    _pyplot().close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


def plot_coverage(
    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]],
    path: str | Path,
    title: str = "",
    budget_s: float | None = None,
) -> Path:
    """Coverage against simulated time: each label's runs faint, their mean bold (after the last run of
    a label ends, it holds its final value)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, runs) in enumerate(curves.items()):
        col = colors[k % len(colors)]
        t_end = max(float(t[-1]) for t, _ in runs) if runs else 0.0
        grid_t = np.linspace(0.0, t_end, 400)
        stack = []
        for t, c in runs:
            ax.plot(t, 100 * c, color=col, alpha=0.15, lw=0.8)
            stack.append(np.interp(grid_t, t, c, left=0.0, right=float(c[-1])))
        if stack:
            ax.plot(grid_t, 100 * np.mean(stack, axis=0), color=col, lw=2.0, label=f"{label} (n={len(runs)})")
    if budget_s:
        ax.axvline(budget_s, color="0.5", ls=":", lw=1)
    ax.axhline(95, color="0.6", ls="--", lw=0.8)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("coverage of reachable free space [%]")
    ax.set_ylim(0, 101)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    if curves:
        ax.legend(loc="lower right", fontsize=8)
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def plot_time_split(rows: list[tuple[str, float, float]], path: str | Path, title: str = "") -> Path:
    """Each label's mean exploration time as a bar split into the time toward artefacts (goals whose
    surroundings add next to nothing to coverage_free) and the rest; ``rows`` (label, time, artefacts)
    [s], drawn top to bottom in the order given."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 0.9 + 0.32 * max(len(rows), 1)), dpi=110)
    labels = [r[0] for r in rows]
    art = np.array([r[2] for r in rows], float)
    rest = np.array([r[1] for r in rows], float) - art
    y = np.arange(len(rows))[::-1]
    ax.barh(y, art, color="#d62728", alpha=0.8, label="toward artefacts")
    ax.barh(y, rest, left=art, color="#1f77b4", alpha=0.8, label="the rest")
    for yk, a, r in zip(y, art, rest, strict=True):
        ax.text(a + r + 5, yk, f"{a + r:.0f} s ({100 * a / max(a + r, 1e-9):.0f} %)", va="center", fontsize=7)
    ax.set_yticks(y, labels, fontsize=7)
    ax.set_xlabel("mean exploration time [s]")
    ax.set_xlim(0, max([r[1] for r in rows], default=1.0) * 1.25)
    ax.grid(axis="x", alpha=0.3)
    if title:
        ax.set_title(title, fontsize=9)
    if rows:
        ax.legend(loc="upper right", fontsize=7)  # the fastest, shortest bars are on top
    return save_figure(fig, path)


def plot_losses(curves: dict[str, list[float]], path: str | Path, title: str = "") -> Path:
    """MSE loss per epoch, one curve per label (the paper's training figure)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    for label, losses in curves.items():
        ax.plot(np.arange(1, len(losses) + 1), losses, lw=1.5, label=label)
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE loss")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def plot_paired(
    rows: list[tuple[str, str, float, float]], path: str | Path, title: str = "", goal: float | None = None
) -> Path:
    """Paired differences as dots with their 95 % intervals, one row per (world, baseline): ``rows``
    (world, baseline, mean, half-width), each a share of the baseline's mean time [fraction];
    negative: faster than the baseline. A dashed line at ``goal`` (e.g. -0.10) if given; rows whose
    interval excludes 0 are filled."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 0.9 + 0.34 * max(len(rows), 1)), dpi=110)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    bases = list(dict.fromkeys(r[1] for r in rows))
    y = np.arange(len(rows))[::-1]
    for yk, (_, base, mean, ci) in zip(y, rows, strict=True):
        col = colors[bases.index(base) % len(colors)]
        sig = mean + ci < 0 or mean - ci > 0
        ax.errorbar(100 * mean, yk, xerr=100 * ci, fmt="o", color=col, mfc=col if sig else "white", capsize=3)
        ax.text(100 * (mean + ci) + 0.5, yk, f"{100 * mean:+.1f} ± {100 * ci:.1f} %", va="center", fontsize=7)
    ax.set_yticks(y, [f"{w}: vs {b}" for w, b, _, _ in rows], fontsize=7)
    ax.axvline(0, color="0.3", lw=1)
    if goal is not None:
        ax.axvline(100 * goal, color="#d62728", ls="--", lw=1, label=f"goal {100 * goal:+.0f} %")
        ax.legend(loc="lower right", fontsize=7)
    ax.set_xlabel("paired difference, share of the baseline's mean time [%] (negative: faster)")
    ax.grid(axis="x", alpha=0.3)
    if title:
        ax.set_title(title, fontsize=9)
    return save_figure(fig, path)
