"""The study's plots from a recording (matplotlib, Agg; no display needed), as PNG, SVG or PDF.

- ``amplitude``: per finger, the counted sensors' activation over time in % of each sensor's
  range (``app.recording.units``); a channel of many sensors (the BioTac's 24 electrodes,
  the WTS-FT's 32 cells) is drawn as thin lines with its maximum in bold, a channel of a few
  sensors as one labelled line each; ζ dashed, the finger's contact (C) as a bar on top,
  every phase shaded and named;
- ``heatmap_<t>s``: a spatial hot map (black → brown → red → orange → yellow → white, 0 to
  100 % of range) of each fingertip at one instant, drawn as its type's ``HeatMap`` says:
  the WTS-FT's 8 × 4 cells with their borders, the BioTac's 24 electrodes on its pad, tip up;
- ``imu``: IMU yaw and pitch (deg);
- ``hand``: per finger, the joint targets against the measured positions (the positions the
  controller read, so only while it runs).

Figures are drawn on ``matplotlib.figure.Figure`` (no pyplot state), at the sizes in
``FIGURE_PX``; legends sit to the right of the data, never on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402
from matplotlib.transforms import offset_copy  # noqa: E402

from app.recording.reader import Recording  # noqa: E402
from app.recording.tables import Table, tables  # noqa: E402
from app.recording.units import percent_of_range  # noqa: E402
from drivers.base import FINGERS, HAND_JOINTS  # noqa: E402
from drivers.fingertips.registry import FingertipType, HeatMap, find_fingertip  # noqa: E402

HOT = LinearSegmentedColormap.from_list(
    "graspapp_hot", ["#000000", "#5c2e0e", "#d01010", "#ff8c00", "#ffe600", "#ffffff"])
"""The study's hot scale: black → brown → red → orange → yellow → white."""

DPI = 100
FIGURE_PX: dict[str, tuple[int, int]] = {
    "amplitude": (1400, 900), "heatmap": (1050, 520), "imu": (1400, 500), "hand": (1400, 900)}
"""Pixel size (width, height) of each kind of PNG."""

FORMATS = ("png", "svg", "pdf")

_PHASE_COLOURS = ["#dfe8f5", "#f5ecdf", "#e3f2df", "#f2dfe9", "#ecdff5", "#f5f3df", "#dff2f1", "#efefef",
                  "#f5dfdf", "#e6e6f5"]
_DATA_RIGHT = 0.80
"""The axes end here (fraction of the figure's width); the legends use the rest."""
_MANY = 8
"""A channel with more sensors than this is drawn as a group (thin lines, its maximum bold)."""
REST_FRAMES = 5
"""A filtered type's first frames whose median is each sensor's rest."""


def _figure(kind: str) -> Figure:
    w, h = FIGURE_PX[kind]
    return Figure(figsize=(w / DPI, h / DPI), dpi=DPI)


@dataclass(frozen=True)
class Window:
    """The time span the time plots show (task time, s)."""

    start_s: float
    end_s: float


def _phase_spans(t: dict[str, Table], end_s: float) -> list[tuple[str, float, float]]:
    phases = t.get("phases")
    if phases is None:
        return []
    starts, names = list(phases["time_s"]), list(phases["phase"])
    ends = [*starts[1:], end_s]
    # A phase that ended on the tick it began (idle when the request is already there) is kept: it is
    # named on the plots, with nothing to shade.
    return [(str(n), float(s), float(e)) for n, s, e in zip(names, starts, ends, strict=True) if e >= s]


def _shade(ax: Axes, spans: list[tuple[str, float, float]]) -> None:
    for i, (_, s, e) in enumerate(spans):
        ax.axvspan(s, e, color=_PHASE_COLOURS[i % len(_PHASE_COLOURS)], zorder=0, lw=0)


def _label_phases(ax: Axes, spans: list[tuple[str, float, float]], window: Window) -> None:
    """Every phase's name above ``ax``: flat where it fits, else upright, pushed apart so that
    short neighbours (idle, release) do not overprint, with a tick down to its span."""
    shown = [(n, max(s, window.start_s), min(e, window.end_s)) for n, s, e in spans
             if e >= window.start_s and s <= window.end_s]
    if not shown:
        return
    fig = ax.figure
    width_px = ax.get_position().width * fig.get_figwidth() * fig.dpi
    per_px = (window.end_s - window.start_s) / max(width_px, 1.0)
    char_px, line_px = 6.0, 11.0  # 8 pt text
    placed: list[float] = []
    for name, s, e in shown:
        centre = (s + e) / 2
        flat = (e - s) / per_px >= len(name) * char_px + 6
        x = centre
        if not flat and placed:
            x = max(x, placed[-1] + line_px * per_px)
        placed.append(x + (len(name) * char_px * per_px / 2 if flat else 0.0))
        transform = ax.get_xaxis_transform()
        if flat:
            ax.text(x, 1.01, name, transform=transform, ha="center", va="bottom", fontsize=8, clip_on=False)
        else:
            ax.text(x, 1.03, name, transform=transform, ha="center", va="bottom", fontsize=8, rotation=90,
                    clip_on=False)
            ax.plot([centre, x], [1.0, 1.03], transform=transform, color="0.4", lw=0.6, clip_on=False)


def _end(t: dict[str, Table]) -> float:
    return max((float(tab["time_s"][-1]) for tab in t.values() if len(tab["time_s"])), default=1.0)


def run_window(t: dict[str, Table]) -> Window:
    """The whole run: from task time 0 to the last message."""
    return Window(0.0, _end(t))


def _title(rec: Recording) -> str:
    i = rec.info
    cut = ("  [recording cut short]" if rec.cut_short else "") + ("  [recording damaged]" if rec.damaged else "")
    return f"{i.get('task', '?')}: {i.get('object', '')} {i.get('mass_g', '')} g, {i.get('fingertip', '')}, " \
           f"seed {i.get('seed', '')}, {i.get('backend', '')}{cut}"


def _time_axes(ax: Axes, spans: list[tuple[str, float, float]], window: Window) -> None:
    _shade(ax, spans)
    ax.set_xlim(window.start_s, window.end_s)
    ax.grid(alpha=0.3)


def _finger_axes(kind: str, t: dict[str, Table], window: Window | None) -> tuple[Figure, list[Axes]]:
    """A figure of one time axes per finger, over ``window`` (default: the run), the phases shaded
    on each and named above the first."""
    window = window or run_window(t)
    fig = _figure(kind)
    axes = list(fig.subplots(3, 1, sharex=True))
    fig.subplots_adjust(left=0.08, right=_DATA_RIGHT, top=0.86, bottom=0.07, hspace=0.12)
    spans = _phase_spans(t, _end(t))
    for ax in axes:
        _time_axes(ax, spans, window)
    _label_phases(axes[0], spans, window)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


# -- units ------------------------------------------------------------------------------------------

def _tip(rec: Recording) -> FingertipType | None:
    return find_fingertip(rec.info.get("fingertip", ""))


def _sensor_names(table: Table) -> list[str]:
    return [n for n in table if n not in ("time_s", "tick", "active", "contact")]


def sensor_rest(rec: Recording, t: dict[str, Table], finger: str) -> np.ndarray | float:
    """Each counted sensor's resting counts: where eq. 1's reference starts (the finger's first
    frames, before anything touches it) for a filtered type; 0 counts for one without the filter.
    Half the span when a filtered type's frames were not read (the smallest range it can have)."""
    tip = _tip(rec)
    if tip is None or not tip.filtered:
        return 0.0
    frames = t.get(f"frames_{finger}")
    channels = [c for c in rec.info.get("channels", "").split(",") if c in tip.channels]
    if frames is None or not channels or not len(frames["time_s"]):
        return tip.saturation_counts / 2
    words = [tip.frame_words[s] for s in tip.slots(channels)]
    first = np.array([frames[w][:REST_FRAMES] for w in words], dtype=float)  # the noise averages out
    return np.median(first, axis=1)


def activation_percent(rec: Recording, t: dict[str, Table], finger: str) -> tuple[np.ndarray, list[str],
                                                                                  np.ndarray] | None:
    """(times (n,), sensor names, activations (n, sensors) in % of range) of one finger, or None."""
    table = t.get(f"activation_{finger}")
    tip = _tip(rec)
    if table is None:
        return None
    names = _sensor_names(table)
    fraction = np.column_stack([table[n] for n in names]) if names else np.zeros((len(table["time_s"]), 0))
    full_scale = float(rec.info.get("full_scale_counts", "nan"))
    saturation = tip.saturation_counts if tip is not None else 4095
    if not np.isfinite(full_scale):  # an old recording: its fractions stand as they are
        return table["time_s"], names, np.clip(100 * fraction, 0, 100)
    return table["time_s"], names, percent_of_range(fraction, full_scale, sensor_rest(rec, t, finger), saturation)


def _zeta_percent(rec: Recording, t: dict[str, Table], finger: str, n: int) -> np.ndarray | None:
    """ζ in % of each sensor's range (it is a fraction of full_scale_counts: one count threshold)."""
    zeta = float(rec.info.get("zeta", "nan"))
    full_scale = float(rec.info.get("full_scale_counts", "nan"))
    tip = _tip(rec)
    if not (np.isfinite(zeta) and np.isfinite(full_scale)) or tip is None:
        return None
    rest = np.broadcast_to(np.asarray(sensor_rest(rec, t, finger), dtype=float), (n,))
    return percent_of_range(np.full(n, zeta), full_scale, rest, tip.saturation_counts)


def _groups(rec: Recording, names: list[str]) -> list[tuple[str, list[int]]]:
    """The sensors by the type's channels (index lists into ``names``), in the detector's order."""
    tip = _tip(rec)
    index = {n: i for i, n in enumerate(names)}
    out: list[tuple[str, list[int]]] = []
    if tip is not None:
        for channel in [c for c in rec.info.get("channels", "").split(",") if c in tip.channels]:
            members = [index[s] for s in tip.channels[channel].sensors if s in index]
            if members:
                out.append((channel, members))
    seen = {i for _, members in out for i in members}
    rest = [i for i in range(len(names)) if i not in seen]
    if rest:
        out.append(("other", rest))
    return out


# -- figures ----------------------------------------------------------------------------------------

def amplitude_figure(rec: Recording, t: dict[str, Table], window: Window | None = None) -> Figure:
    fig, axes = _finger_axes("amplitude", t, window)
    for ax, finger in zip(axes, FINGERS, strict=True):
        data = activation_percent(rec, t, finger)
        if data is None:
            ax.text(0.5, 0.5, "no activations recorded", ha="center", va="center", transform=ax.transAxes)
        else:
            times, names, pct = data
            _draw_groups(ax, rec, times, names, pct)
            zeta = _zeta_percent(rec, t, finger, len(names))
            if zeta is not None and len(zeta):
                lo, hi = float(zeta.min()), float(zeta.max())
                span = f"{lo:.0f} %" if hi - lo < 0.5 else f"{lo:.1f}-{hi:.1f} %"
                ax.axhline(float(np.median(zeta)), color="k", ls="--", lw=0.9,
                           label=f"zeta ({span} of range)")
            contact = t.get(f"activation_{finger}", {}).get("contact")
            if contact is not None and contact.any():
                ax.fill_between(times, 101, 106, where=contact, step="post", color="#2e9e44", lw=0,
                                label="contact C = 1")
        ax.set_ylim(-2, 108)
        ax.set_ylabel(f"{finger}\n% of range")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.suptitle(f"sensor activation per finger, % of each sensor's range (rest to saturation)\n{_title(rec)}",
                 fontsize=10)
    return fig


def _draw_groups(ax: Axes, rec: Recording, times: np.ndarray, names: list[str], pct: np.ndarray) -> None:
    """A many-sensor channel as thin lines and its maximum; a few-sensor channel line by line."""
    palette = iter(matplotlib.colormaps["tab10"](np.arange(10)))
    for channel, members in _groups(rec, names):
        if len(members) > _MANY:
            colour = next(palette)
            for i in members:
                ax.plot(times, pct[:, i], color=colour, lw=0.4, alpha=0.35)
            ax.plot(times, pct[:, members].max(axis=1), color=colour, lw=1.4,
                    label=f"{channel}: max of {len(members)} (thin: each)")
        else:
            for i in members:
                ax.plot(times, pct[:, i], color=next(palette), lw=1.0, label=names[i])


def _value_at(table: Table | None, names: Sequence[str], at_s: float) -> np.ndarray | None:
    if table is None or not len(table["time_s"]):
        return None
    i = int(np.searchsorted(table["time_s"], at_s, side="right")) - 1
    i = max(i, 0)
    return np.array([table[n][i] for n in names], dtype=float)


def _heatmap(rec: Recording) -> HeatMap | None:
    tip = _tip(rec)
    return None if tip is None else tip.heatmap


def fingertip_values(rec: Recording, t: dict[str, Table], finger: str, at_s: float) -> np.ndarray | None:
    """Activation in % of range (0..100) of the heat map's sensors at ``at_s``: 32 WTS cells, or
    the 24 BioTac electrodes (None when not recorded)."""
    heatmap, tip = _heatmap(rec), _tip(rec)
    if heatmap is None or tip is None:
        return None
    data = activation_percent(rec, t, finger)
    if data is not None and all(n in data[1] for n in heatmap.sensors):
        times, names, pct = data
        i = max(int(np.searchsorted(times, at_s, side="right")) - 1, 0)
        return np.array([pct[i, names.index(n)] for n in heatmap.sensors]) if len(times) else None
    frames = t.get(f"frames_{finger}")
    if heatmap.raw_words and frames is not None and all(n in frames for n in heatmap.raw_words):
        raw = _value_at(frames, heatmap.raw_words, at_s)
        return None if raw is None else np.clip(100 * raw / tip.saturation_counts, 0, 100)
    return None


def heatmap_figure(rec: Recording, t: dict[str, Table], at_s: float) -> Figure:
    fig = _figure("heatmap")
    axes = fig.subplots(1, 3)
    fig.subplots_adjust(left=0.03, right=0.84, top=0.82, bottom=0.08, wspace=0.3)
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
        assert heatmap is not None  # values come only with a known type
        if heatmap.grid is not None:
            image = _grid(ax, heatmap.grid, values)
        elif heatmap.points_mm is not None and heatmap.outline_mm is not None:
            image = _pad(ax, heatmap, values)
    if image is not None:
        cax = fig.add_axes((0.905, 0.12, 0.018, 0.66))
        fig.colorbar(image, cax=cax, label="activation, % of range (rest to saturation)")
    fig.suptitle(f"fingertips at {at_s:.2f} s, the pad facing you, tip up\n{_title(rec)}", fontsize=10)
    return fig


def _grid(ax: Axes, grid: tuple[int, int], values: np.ndarray):  # noqa: ANN202 - a matplotlib mappable
    """Cells as a grid with their borders: row 0 (the finger's base) at the bottom, the tip up."""
    rows, cols = grid
    image = ax.pcolormesh(np.arange(cols + 1) - 0.5, np.arange(rows + 1) - 0.5, values.reshape(grid),
                          cmap=HOT, vmin=0.0, vmax=100.0, edgecolors="#7a7a7a", linewidth=0.8)
    ax.set_xlim(-0.5, cols - 0.5)
    ax.set_ylim(-0.5, rows - 0.5)
    ax.set_aspect("equal")
    if rows > 1 or cols > 1:
        ax.set_xticks(range(cols))
        ax.set_yticks(range(rows))
        ax.tick_params(labelsize=7, length=0)
        ax.set_xlabel("column (across the finger)", fontsize=8)
        ax.set_ylabel("row: base (0) to tip", fontsize=8)
    _orientation(ax)
    return image


def _pad(ax: Axes, heatmap: HeatMap, values: np.ndarray):  # noqa: ANN202 - a matplotlib mappable
    """The electrodes as dots on the pad's outline, tip up (x across the finger, mm)."""
    assert heatmap.points_mm is not None and heatmap.outline_mm is not None
    cx, cy, w, h = heatmap.outline_mm
    ax.add_patch(Ellipse((cx, cy), w, h, facecolor="#202020", edgecolor="#808080", zorder=0))
    xy = heatmap.points_mm
    image = ax.scatter(xy[:, 0], xy[:, 1], c=values, cmap=HOT, vmin=0.0, vmax=100.0, s=260,
                       edgecolors="#909090", linewidths=0.6, zorder=1)
    for (x, y), name in zip(xy, heatmap.sensors, strict=True):
        ax.text(x, y - 2.1, name.removeprefix("E"), ha="center", va="top", fontsize=5.5, color="#b0b0b0", zorder=2)
    ax.set_xlim(cx - w / 2 - 1, cx + w / 2 + 1)
    ax.set_ylim(cy - h / 2 - 1, cy + h / 2 + 1)
    ax.set_aspect("equal")
    ax.set_facecolor("white")
    _orientation(ax)
    return image


def _orientation(ax: Axes) -> None:
    """Which way the finger points: an arrow beside the pad from its base up to its tip."""
    beside = offset_copy(ax.transAxes, ax.figure, x=16, y=0, units="points")  # clear of the axes' edge
    ax.annotate("", xy=(1.0, 0.9), xytext=(1.0, 0.1), xycoords=beside, textcoords=beside,
                arrowprops={"arrowstyle": "-|>", "lw": 0.9, "color": "0.3"}, annotation_clip=False)
    ax.text(1.0, 0.92, "tip", transform=beside, ha="center", va="bottom", fontsize=8)
    ax.text(1.0, 0.08, "base", transform=beside, ha="center", va="top", fontsize=8)


def imu_figure(rec: Recording, t: dict[str, Table], window: Window | None = None) -> Figure:
    window = window or run_window(t)
    fig = _figure("imu")
    ax = fig.subplots()
    fig.subplots_adjust(left=0.08, right=_DATA_RIGHT, top=0.78, bottom=0.12)
    spans = _phase_spans(t, _end(t))
    _time_axes(ax, spans, window)
    _label_phases(ax, spans, window)
    imu = t.get("imu")
    if imu is not None:
        ax.plot(imu["time_s"], np.degrees(imu["yaw_rad"]), label="yaw (horizontal)", lw=1.0)
        ax.plot(imu["time_s"], np.degrees(imu["pitch_rad"]), label="pitch (vertical)", lw=1.0)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    else:
        ax.text(0.5, 0.5, "no IMU in this recording", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    fig.suptitle(f"IMU on the back of the hand\n{_title(rec)}", fontsize=10)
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


def hand_figure(rec: Recording, t: dict[str, Table], window: Window | None = None) -> Figure:
    fig, axes = _finger_axes("hand", t, window)
    hand = t.get("hand")
    tt, targets = hand_targets(t)
    if len(tt):  # a target holds until the next one: draw the last to the end of the run
        tt, targets = np.append(tt, max(_end(t), tt[-1])), np.vstack([targets, targets[-1]])
    for k, (ax, finger) in enumerate(zip(axes, FINGERS, strict=True)):
        for j in (2 * k, 2 * k + 1):
            joint = HAND_JOINTS[j]
            colour = "C0" if j % 2 == 0 else "C1"
            if hand is not None:
                ax.plot(hand["time_s"], hand[joint], color=colour, lw=1.2, label=f"{joint} position (read)")
            if len(tt):
                ax.step(tt, targets[:, j], where="post", color=colour, ls="--", lw=0.9, label=f"{joint} target")
        ax.set_ylabel(f"{finger}\nMaestro units")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.suptitle(f"hand joint targets vs positions (quarter-us; smaller = more closed)\n{_title(rec)}", fontsize=10)
    return fig


def default_instants(t: dict[str, Table], window: Window | None = None,
                     held: Sequence[str] = ("lift", "shake")) -> list[float]:
    """Before contact, when the grasp closed (the first held step's start), and mid-way through the
    longest step held after it (the study's shake): those the run reached, inside the window; the
    window's middle when none is. ``held``: the task's held phases in order (``TaskPlan``)."""
    spans = {name: (s, e) for name, s, e in _phase_spans(t, _end(t))}
    reached = [p for p in held if p in spans]
    out = [float(t["contact"]["time_s"][0])] if "contact" in t else [0.0]
    if reached:
        out.append(spans[reached[0]][0])
    elif "grasp" in spans:
        out.append(spans["grasp"][1])
    if len(reached) > 1:
        s, e = max((spans[p] for p in reached[1:]), key=lambda span: span[1] - span[0])
        out.append((s + e) / 2)
    if window is None:
        return out
    inside = [x for x in out if window.start_s <= x <= window.end_s]
    return inside or [(window.start_s + window.end_s) / 2]


def write_plots(rec: Recording, out_dir: Path, at: Sequence[float] | None = None, fmt: str = "png",
                window: Window | None = None, held: Sequence[str] = ("lift", "shake")) -> list[Path]:
    """Write every plot for ``rec`` into ``out_dir`` as ``fmt`` files; returns the files written.
    ``held``: the task's held phases in order, for the heat maps' default instants."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown plot format {fmt!r}; known: {', '.join(FORMATS)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    t = tables(rec)
    written = []
    for name, fig in (("amplitude", amplitude_figure(rec, t, window)), ("imu", imu_figure(rec, t, window)),
                      ("hand", hand_figure(rec, t, window))):
        path = out_dir / f"{name}.{fmt}"
        fig.savefig(path, dpi=DPI, format=fmt)
        written.append(path)
    for at_s in at if at else default_instants(t, window, held):
        path = out_dir / f"heatmap_{at_s:07.2f}s.{fmt}"
        heatmap_figure(rec, t, at_s).savefig(path, dpi=DPI, format=fmt)
        written.append(path)
    return written
