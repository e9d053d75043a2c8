"""The files a run writes besides its models: the progress table and the curve figure.

Every file goes through :func:`replaced`: written to a temporary file beside its target and
renamed into place, so a reader never sees half a file and a failed write (a full disk, a kill)
leaves the previous file as it was, with no temporary file behind.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["curve_figure", "plot_curve", "replaced", "write_bytes", "write_csv", "write_text"]


@contextlib.contextmanager
def replaced(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) to write to; renamed onto ``path`` if the block succeeds.

    Example:
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as d:
        ...     with replaced(Path(d) / "a.txt") as tmp:
        ...         _ = tmp.write_text("new")
        ...     sorted(p.name for p in Path(d).iterdir())
        ['a.txt']
    """
    target = Path(path)
    tmp = target.with_name(f".{target.name}.tmp{target.suffix}")
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through :func:`replaced`."""
    with replaced(path) as tmp:
        tmp.write_text(text)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through :func:`replaced`."""
    with replaced(path) as tmp:
        tmp.write_bytes(data)


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``rows`` (dicts; the columns in order of first appearance, ``nan`` as an empty cell)
    to ``path`` through :func:`replaced`."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with replaced(path) as tmp, tmp.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})


def curve_figure(rows: Sequence[Mapping[str, float]], metric: str, title: str = "") -> Any:
    """The figure :func:`plot_curve` writes (a matplotlib ``Figure``).

    Panels against env steps: the exploration metric; the reward components (raw values before
    normalisation: on a log scale when all are positive, else a symmetric log scale whose linear
    band is a decade below the smallest value, so its ticks do not overlap; every term's
    ``total`` dashed and drawn first, so the parts stay visible on top of it); and the reward
    models' accuracies (SEMI's alignment accuracy and its chance level) when present. A
    component's colour follows from its name alone, so the SB3 and RLlib curves of one reward
    match. Legends sit right of the panels, clear of the data. Every line has point markers, so
    a one-iteration run shows its single point.

    Built on ``matplotlib.figure.Figure`` with the Agg canvas: no ``pyplot``, no GUI backend, and
    nothing to close (the figure is freed with its last reference).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    steps = [r["timesteps"] for r in rows]
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    comp_keys = sorted(k for k in keys if k.startswith("reward/"))
    colours = {k: f"C{i % 10}" for i, k in enumerate(comp_keys)}  # by name, not by column order
    # totals first (underneath), the parts they sum after them
    comp_keys.sort(key=lambda k: 0 if k.rsplit("/", 1)[-1] == "total" else 1)
    acc_keys = [k for k in keys if "accuracy" in k or k.endswith("_chance")]
    panels = 2 + bool(acc_keys)
    fig = Figure(figsize=(9, 2.6 * panels + 0.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(panels, 1, sharex=True)
    ax0, ax1 = axes[0], axes[1]
    ax0.plot(steps, [r.get(metric, math.nan) for r in rows], "o-")
    ax0.set_ylabel(metric.replace("_", " "))
    ax0.set_title(title)
    for z, key in enumerate(comp_keys):
        total = key.rsplit("/", 1)[-1] == "total"
        ax1.plot(steps, [r.get(key, math.nan) for r in rows], "--" if total else "-", marker="o",
                 markersize=3, linewidth=2.5 if total else 1.5, alpha=0.6 if total else 1.0, zorder=2 + z,
                 color=colours[key], label=key.split("/", 1)[1])
    signed = [r[k] for r in rows for k in comp_keys if k in r and math.isfinite(r[k])]
    values = [abs(v) for v in signed if v != 0]
    if values and all(v > 0 for v in signed):
        ax1.set_yscale("log")
    elif values:
        ax1.set_yscale("symlog", linthresh=max(min(values) / 10, 1e-12), linscale=0.3)
    ax1.set_ylabel("mean per step")
    if any(k.endswith("/total") for k in comp_keys):
        ax1.set_title("parts and total raw; intrinsic_reward is what the agent gets (normalised). total: the reward "
                      "a term scores\n(SEMI: its parts, each divided by its running scale, then summed)", fontsize=7)
    if comp_keys:
        ax1.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    if acc_keys:
        for key in acc_keys:
            axes[2].plot(steps, [r.get(key, math.nan) for r in rows], "--" if key.endswith("_chance") else "-",
                         marker="o", markersize=3, label=key)
        axes[2].set_ylabel("accuracy")
        axes[2].legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    if len(steps) == 1:  # one point: give the x axis a width so the point is not on the frame
        for ax in axes:
            ax.set_xlim(steps[0] * 0.5, steps[0] * 1.5 + 1)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("environment steps")
    fig.tight_layout()
    return fig


def plot_curve(rows: Sequence[Mapping[str, float]], metric: str, path: Path, title: str = "") -> Path:
    """Write :func:`curve_figure` to ``path`` (PNG) and return ``path``."""
    fig = curve_figure(rows, metric, title)
    with replaced(path) as tmp:
        fig.savefig(tmp, dpi=100)
    return path
