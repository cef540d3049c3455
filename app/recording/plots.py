"""The study's plots from a recording, as PNG files (matplotlib, Agg; no display needed).

- ``amplitude.png``: per finger, each counted sensor's activation over time
  (% of the profile's full-scale range, one line per sensor), ζ dashed, the
  task's phases shaded;
- ``heatmap_<t>s.png``: a spatial hot map (black → brown → red → orange →
  yellow → white) of each fingertip at one instant, drawn as its type's
  ``HeatMap`` says: the WTS-FT's 4 × 8 cells, or the BioTac's 24 electrodes;
- ``imu.png``: IMU yaw and pitch (deg);
- ``hand.png``: per finger, the joint targets against the measured positions
  (the positions the controller read, so only while it runs).

Figures are drawn on ``matplotlib.figure.Figure`` (no pyplot state), at the
sizes in ``FIGURE_PX``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from app.recording.reader import Recording  # noqa: E402
from app.recording.tables import Table, tables  # noqa: E402
from drivers.base import FINGERS, HAND_JOINTS  # noqa: E402
from drivers.fingertips.registry import HeatMap, find_fingertip  # noqa: E402

HOT = LinearSegmentedColormap.from_list(
    "graspapp_hot", ["#000000", "#5c2e0e", "#d01010", "#ff8c00", "#ffe600", "#ffffff"])
"""The study's hot scale: black → brown → red → orange → yellow → white."""

DPI = 100
FIGURE_PX: dict[str, tuple[int, int]] = {
    "amplitude": (1200, 900), "heatmap": (1050, 500), "imu": (1200, 500), "hand": (1200, 900)}
"""Pixel size (width, height) of each kind of PNG."""

_PHASE_COLOURS = ["#dfe8f5", "#f5ecdf", "#e3f2df", "#f2dfe9", "#ecdff5", "#f5f3df", "#dff2f1", "#efefef"]


def _figure(kind: str) -> Figure:
    w, h = FIGURE_PX[kind]
    return Figure(figsize=(w / DPI, h / DPI), dpi=DPI)


def _phase_spans(t: dict[str, Table], end_s: float) -> list[tuple[str, float, float]]:
    phases = t.get("phases")
    if phases is None:
        return []
    starts, names = list(phases["time_s"]), list(phases["phase"])
    ends = [*starts[1:], end_s]
    return [(str(n), float(s), float(e)) for n, s, e in zip(names, starts, ends, strict=True) if e > s]


def _shade(ax, spans: list[tuple[str, float, float]], label: bool) -> None:  # noqa: ANN001
    total = spans[-1][2] - spans[0][1] if spans else 1.0
    for i, (name, s, e) in enumerate(spans):
        ax.axvspan(s, e, color=_PHASE_COLOURS[i % len(_PHASE_COLOURS)], zorder=0, lw=0)
        if label and e - s >= 0.04 * total:  # short phases stay unlabelled rather than overprinted
            ax.text((s + e) / 2, 1.01, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                    fontsize=7, clip_on=False)


def _end(t: dict[str, Table]) -> float:
    return max((float(tab["time_s"][-1]) for tab in t.values() if len(tab["time_s"])), default=1.0)


def _title(rec: Recording) -> str:
    i = rec.info
    cut = "  [recording cut short]" if rec.cut_short else ""
    return f"{i.get('task', '?')}: {i.get('object', '')} {i.get('mass_g', '')} g, {i.get('fingertip', '')}, " \
           f"seed {i.get('seed', '')}, {i.get('backend', '')}{cut}"


def amplitude_figure(rec: Recording, t: dict[str, Table]) -> Figure:
    fig = _figure("amplitude")
    axes = fig.subplots(3, 1, sharex=True)
    spans = _phase_spans(t, _end(t))
    zeta = float(rec.info.get("zeta", "nan"))
    for k, (ax, finger) in enumerate(zip(axes, FINGERS, strict=True)):
        _shade(ax, spans, label=k == 0)
        table = t.get(f"activation_{finger}")
        if table is not None:
            names = [n for n in table if n not in ("time_s", "tick", "active", "contact")]
            colours = matplotlib.colormaps["viridis"](np.linspace(0, 0.95, max(len(names), 1)))
            for name, colour in zip(names, colours, strict=False):
                ax.plot(table["time_s"], 100 * table[name], lw=0.8, color=colour, label=name)
        if np.isfinite(zeta):
            ax.axhline(100 * zeta, color="k", ls="--", lw=0.8, label=f"zeta {100 * zeta:g} %")
        ax.set_ylabel(f"{finger}\nactivation, % of full scale")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"sensor activation per finger - {_title(rec)}", fontsize=10)
    return fig


def _value_at(table: Table | None, names: Sequence[str], at_s: float) -> np.ndarray | None:
    if table is None or not len(table["time_s"]):
        return None
    i = int(np.searchsorted(table["time_s"], at_s, side="right")) - 1
    i = max(i, 0)
    return np.array([table[n][i] for n in names], dtype=float)


def _heatmap(rec: Recording) -> HeatMap | None:
    tip = find_fingertip(rec.info.get("fingertip", ""))
    return None if tip is None else tip.heatmap


def fingertip_values(rec: Recording, t: dict[str, Table], finger: str, at_s: float) -> np.ndarray | None:
    """Activation (fraction of full scale) of the heat map's sensors at ``at_s``: 32 WTS
    cells, or the 24 BioTac electrodes (None when not recorded)."""
    heatmap = _heatmap(rec)
    if heatmap is None:
        return None
    table = t.get(f"activation_{finger}")
    if table is not None and all(n in table for n in heatmap.sensors):
        return _value_at(table, heatmap.sensors, at_s)
    frames = t.get(f"frames_{finger}")
    if heatmap.raw_words and frames is not None and all(n in frames for n in heatmap.raw_words):
        raw = _value_at(frames, heatmap.raw_words, at_s)
        return None if raw is None else raw / 4095.0
    return None


def heatmap_figure(rec: Recording, t: dict[str, Table], at_s: float) -> Figure:
    fig = _figure("heatmap")
    axes = fig.subplots(1, 3)
    heatmap = _heatmap(rec)
    image = None
    for ax, finger in zip(axes, FINGERS, strict=True):
        values = fingertip_values(rec, t, finger, at_s)
        ax.set_title(finger, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
        if values is None:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
            continue
        values = np.clip(values, 0.0, 1.0)
        assert heatmap is not None  # values come only with a known type
        if heatmap.grid is not None:
            image = ax.imshow(values.reshape(heatmap.grid), cmap=HOT, vmin=0.0, vmax=1.0, origin="upper",
                              interpolation="nearest")
        elif heatmap.points_mm is not None and heatmap.outline_mm is not None:
            cx, cy, w, h = heatmap.outline_mm
            ax.add_patch(Ellipse((cx, cy), w, h, facecolor="#202020", edgecolor="#808080", zorder=0))
            xy = heatmap.points_mm
            image = ax.scatter(xy[:, 0], xy[:, 1], c=values, cmap=HOT, vmin=0.0, vmax=1.0, s=260,
                               edgecolors="#606060", linewidths=0.5, zorder=1)
            ax.set_xlim(cx - w / 2 - 1, cx + w / 2 + 1)
            ax.set_ylim(cy - h / 2 - 1, cy + h / 2 + 1)
            ax.set_aspect("equal")
            ax.set_facecolor("white")
    if image is not None:
        fig.colorbar(image, ax=list(axes), fraction=0.03, label="activation (fraction of full scale)")
    fig.suptitle(f"fingertips at {at_s:.2f} s - {_title(rec)}", fontsize=10)
    return fig


def imu_figure(rec: Recording, t: dict[str, Table]) -> Figure:
    fig = _figure("imu")
    ax = fig.subplots()
    _shade(ax, _phase_spans(t, _end(t)), label=True)
    imu = t.get("imu")
    if imu is not None:
        ax.plot(imu["time_s"], np.degrees(imu["yaw_rad"]), label="yaw (horizontal)", lw=1.0)
        ax.plot(imu["time_s"], np.degrees(imu["pitch_rad"]), label="pitch (vertical)", lw=1.0)
        ax.legend(loc="upper right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no IMU in this recording", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    ax.grid(alpha=0.3)
    fig.suptitle(f"IMU on the back of the hand - {_title(rec)}", fontsize=10)
    return fig


def hand_targets(t: dict[str, Table]) -> tuple[np.ndarray, np.ndarray]:
    """All targets sent, over time: the controller's and the other hand moves', merged. (n,), (n, 6)."""
    parts = []
    for name, prefix in (("hand_targets", ""), ("grasp_command", "target_")):
        table = t.get(name)
        if table is not None:
            parts.append((table["time_s"], np.column_stack([table[prefix + j] for j in HAND_JOINTS])))
    if not parts:
        return np.zeros(0), np.zeros((0, 6))
    times = np.concatenate([p[0] for p in parts])
    values = np.vstack([p[1] for p in parts])
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


def hand_figure(rec: Recording, t: dict[str, Table]) -> Figure:
    fig = _figure("hand")
    axes = fig.subplots(3, 1, sharex=True)
    spans = _phase_spans(t, _end(t))
    hand = t.get("hand")
    tt, targets = hand_targets(t)
    if len(tt):  # a target holds until the next one: draw the last to the end of the run
        tt, targets = np.append(tt, max(_end(t), tt[-1])), np.vstack([targets, targets[-1]])
    for k, (ax, finger) in enumerate(zip(axes, FINGERS, strict=True)):
        _shade(ax, spans, label=k == 0)
        for j in (2 * k, 2 * k + 1):
            joint = HAND_JOINTS[j]
            colour = "C0" if j % 2 == 0 else "C1"
            if hand is not None:
                ax.plot(hand["time_s"], hand[joint], color=colour, lw=1.2, label=f"{joint} position (read)")
            if len(tt):
                ax.step(tt, targets[:, j], where="post", color=colour, ls="--", lw=0.9, label=f"{joint} target")
        ax.set_ylabel(f"{finger}\nMaestro units")
        ax.legend(loc="lower left", fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"hand joint targets vs positions (quarter-us; smaller = more closed) - {_title(rec)}", fontsize=10)
    return fig


def default_instants(t: dict[str, Table]) -> list[float]:
    """Before contact, when the grasp closed, and mid-shake (those the run reached)."""
    spans = {name: (s, e) for name, s, e in _phase_spans(t, _end(t))}
    out = [float(t["contact"]["time_s"][0])] if "contact" in t else [0.0]
    if "lift" in spans:
        out.append(spans["lift"][0])
    elif "grasp" in spans:
        out.append(spans["grasp"][1])
    if "shake" in spans:
        out.append(sum(spans["shake"]) / 2)
    return out


def write_plots(rec: Recording, out_dir: Path, at: Sequence[float] | None = None) -> list[Path]:
    """Write every plot for ``rec`` into ``out_dir``; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    t = tables(rec)
    written = []
    for name, fig in (("amplitude", amplitude_figure(rec, t)), ("imu", imu_figure(rec, t)),
                      ("hand", hand_figure(rec, t))):
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=DPI)
        written.append(path)
    for at_s in at if at else default_instants(t):
        path = out_dir / f"heatmap_{at_s:07.2f}s.png"
        heatmap_figure(rec, t, at_s).savefig(path, dpi=DPI)
        written.append(path)
    return written
