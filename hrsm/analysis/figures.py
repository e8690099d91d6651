"""The paper's figures from a run's log: one PNG per figure kind, and with/without comparisons.

Each figure kind mirrors figures of Chihi, Ben Hassine, Hu (Appl. Sci. 2025, §6):

    contact_states             contact state of each link over time         Figs. 10, 18
    normal_force               unfiltered and filtered force-link force     Figs. 11-12, 19-20
    ee_tracking                end-effector position and velocity errors    Figs. 13-14
    desired_joint_velocities   the joint reference rates q̇_d that move      Figs. 8, 17
    object_position_error      object centre minus its reference            Fig. 21
    object_wrench              sums of external forces and torques on it    Figs. 22-23
    base_attitude              base roll, pitch, yaw                        Fig. 24

A kind is built in two steps, so that a comparison can draw two runs on shared axes:
``prepare(log, info, spec)`` extracts what to plot, or returns None when the run lacks the
channels (no object, no attitude base, no controller signals ...); ``draw(axes, data, spec)``
draws it. The "filtered" normal force is a centred moving average over
:data:`FILTER_WINDOW_S` = 50 ms (the paper does not say how it filtered): about seven
durations of the Hertz impacts the physics step is sized for (6.6 ms,
hrsm.sim.config.default_physics_step), so impact spikes are averaged out, and no longer than
the impedance time constants M_H,d / B_H,d (50 ms in scenario 1, 80 ms in scenario 2).

Figures are drawn with the object-oriented API on the Agg backend (no window, no pyplot
state), at :data:`DPI` dots per inch.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pinocchio as pin
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from hrsm.analysis.metrics import MetricsSpec, contact_transitions, moving_average
from hrsm.errors import InvalidParameterError
from hrsm.model.serialize import world_from_run_info

__all__ = [
    "CAPTION_WITH",
    "CAPTION_WITHOUT",
    "DPI",
    "FIGURE_KINDS",
    "FILTER_WINDOW_S",
    "FigureKind",
    "TipTracking",
    "figure_titles",
    "make_comparison_figures",
    "make_figures",
    "tip_tracking",
]

Log = Mapping[str, np.ndarray]
Info = Mapping[str, Any]

#: Width of the moving average that gives the "filtered" normal force [s].
FILTER_WINDOW_S = 0.05
#: Resolution of the PNGs [dots per inch].
DPI = 110
#: Captions of the two columns of a comparison figure, as the paper lays them out.
CAPTION_WITHOUT = "(a) without impedance"
CAPTION_WITH = "(b) with impedance"

_WIDTH_IN = 8.0
_PANEL_HEIGHT_IN = 2.8
_MAX_RASTER_COLUMNS = 2000
_MAX_KINEMATICS_SAMPLES = 4000
_AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


@dataclass(frozen=True)
class FigureKind:
    """One figure of the paper.

    Attributes:
        name: File stem and key of the figure (``<name>.png``).
        title: What it shows and the paper figures it mirrors.
        panels: Number of stacked axes.
        prepare: ``(log, info, spec) -> data`` or None when the run lacks the channels.
        draw: ``(axes, data, spec) -> None``, one axes per panel.
    """

    name: str
    title: str
    panels: int
    prepare: Callable[[Log, Info, MetricsSpec], Any]
    draw: Callable[[Sequence[Axes], Any, MetricsSpec], None]


class TipTracking(NamedTuple):
    """End-effector (tip frame) states of a run and of its joint reference, world frame.

    Attributes:
        time: Sample times [s], shape (S,).
        position, position_reference: Tip position [m], shape (S, 3).
        velocity, velocity_reference: Tip linear velocity [m/s], shape (S, 3).
    """

    time: np.ndarray
    position: np.ndarray
    position_reference: np.ndarray
    velocity: np.ndarray
    velocity_reference: np.ndarray

    @property
    def position_error(self) -> np.ndarray:
        """Actual minus reference tip position [m], shape (S, 3)."""
        return self.position - self.position_reference

    @property
    def velocity_error(self) -> np.ndarray:
        """Actual minus reference tip velocity [m/s], shape (S, 3)."""
        return self.velocity - self.velocity_reference


def tip_tracking(
    log: Log, info: Info, max_samples: int = _MAX_KINEMATICS_SAMPLES
) -> TipTracking | None:
    """Tip position and velocity of the run and of its reference configuration.

    The reference configuration is the logged state with the joints replaced by the
    controller's reference (``ctrl_reference_q``, ``ctrl_reference_v``), as in
    :func:`hrsm.analysis.compute_metrics`; the arm is rebuilt from ``run.json`` with
    :func:`hrsm.model.world_from_run_info`.

    Args:
        log: The run's channels; needs time, q, v, ctrl_reference_q, ctrl_reference_v.
        info: The run's ``run.json`` contents (arm, base_motion, obstacles, free_object).
        max_samples: Evaluate at most this many evenly strided samples.

    Returns:
        The states, or None when a channel or the arm description is missing.
    """
    required = ("time", "q", "v", "ctrl_reference_q", "ctrl_reference_v")
    if any(name not in log for name in required) or "arm" not in info:
        return None
    robot = world_from_run_info(info).robot
    time = np.asarray(log["time"], dtype=float)
    reference_q = np.asarray(log["ctrl_reference_q"], dtype=float)
    reference_v = np.asarray(log["ctrl_reference_v"], dtype=float)
    if time.size == 0 or reference_q.shape[1:] != (robot.n_links,):
        return None
    stride = max(1, math.ceil(time.size / max(1, int(max_samples))))
    rows = np.arange(0, time.size, stride)
    model, data, frame = robot.model, robot.data, robot.tip_frame_id
    states = np.empty((4, rows.size, 3))
    for k, row in enumerate(rows):
        q = np.asarray(log["q"][row, : robot.nq], dtype=float)
        v = np.asarray(log["v"][row, : robot.nv], dtype=float)
        q_ref, v_ref = q.copy(), v.copy()
        q_ref[robot.joint_q_indices] = reference_q[row]
        v_ref[robot.joint_v_indices] = reference_v[row]
        for slot, (qk, vk) in enumerate(((q, v), (q_ref, v_ref))):
            pin.forwardKinematics(model, data, qk, vk)
            pin.updateFramePlacement(model, data, frame)
            states[2 * slot, k] = data.oMf[frame].translation
            states[2 * slot + 1, k] = pin.getFrameVelocity(
                model, data, frame, pin.LOCAL_WORLD_ALIGNED
            ).linear
    return TipTracking(time[rows], states[0], states[2], states[1], states[3])


# ---------------------------------------------------------------------------- helpers
def _time(log: Log) -> np.ndarray | None:
    return np.asarray(log["time"], dtype=float) if "time" in log and len(log["time"]) else None


def _window_samples(time: np.ndarray) -> int:
    """Samples in :data:`FILTER_WINDOW_S` at the log's median sample period."""
    if time.size < 2:
        return 1
    period = float(np.median(np.diff(time)))
    return max(1, round(FILTER_WINDOW_S / period)) if period > 0 else 1


def _shade(ax: Axes, interval: tuple[float, float] | None, label: str) -> None:
    if interval is not None:
        ax.axvspan(*interval, color="0.5", alpha=0.12, lw=0, label=label)


def _components(ax: Axes, time: np.ndarray, values: np.ndarray, symbol: str, unit: str) -> None:
    """Per-axis x, y, z curves and the norm of a (T, 3) world vector."""
    for axis, color in enumerate(_AXIS_COLORS):
        ax.plot(
            time, values[:, axis], color=color, lw=0.8, alpha=0.85, label=f"{symbol}_{'xyz'[axis]}"
        )
    ax.plot(time, np.linalg.norm(values, axis=1), color="black", lw=1.3, label=f"|{symbol}|")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_ylabel(f"{symbol} [{unit}]")


def _legend(ax: Axes) -> None:
    """Legend outside the axes, on the right, so that it never hides a curve."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _time_axis(axes: Sequence[Axes], time: np.ndarray) -> None:
    """The whole run on the time axis; its label under the bottom panel."""
    end = float(time[-1]) if time[-1] > time[0] else float(time[0]) + 1e-3
    for ax in axes:
        ax.set_xlim(float(time[0]), end)
    axes[-1].set_xlabel("time [s]")


def _ranges(links: Sequence[int]) -> list[tuple[int, int]]:
    """Contiguous runs of sorted link numbers: (first, last) pairs."""
    runs: list[tuple[int, int]] = []
    for link in sorted(set(int(n) for n in links)):
        if runs and link == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], link)
        else:
            runs.append((link, link))
    return runs


def _links_text(links: Sequence[int]) -> str:
    return ", ".join(f"{a}" if a == b else f"{a}–{b}" for a, b in _ranges(links))


# --------------------------------------------------------------- contact states (Figs. 10, 18)
def _prepare_contact_states(log: Log, info: Info, spec: MetricsSpec) -> dict[str, Any] | None:
    time = _time(log)
    if time is None or "link_in_contact" not in log:
        return None
    in_contact = np.asarray(log["link_in_contact"], dtype=bool)
    state = in_contact.astype(np.int8)
    has_object = "link_object_contact" in log
    if has_object:
        state[np.asarray(log["link_object_contact"], dtype=bool)] = 2
    # Max-pool in time so that a contact shorter than a pixel column still shows.
    columns = min(time.size, _MAX_RASTER_COLUMNS)
    starts = np.linspace(0, time.size, columns + 1).astype(int)[:-1]
    raster = np.maximum.reduceat(state, starts, axis=0)
    n_links = in_contact.shape[1]
    links = [n for n in spec.impedance_links if 1 <= n <= n_links]
    return {
        "extent": (float(time[0]), float(time[-1])),
        "raster": raster,
        "n_links": n_links,
        "has_object": has_object,
        "impedance_links": links,
        "transitions": contact_transitions(in_contact, links),
    }


def _draw_contact_states(axes: Sequence[Axes], data: dict[str, Any], spec: MetricsSpec) -> None:
    ax = axes[0]
    n_links = data["n_links"]
    for first, last in _ranges(data["impedance_links"]):
        ax.axhspan(first - 0.5, last + 0.5, color="gold", alpha=0.25, lw=0, zorder=0)
    colormap = ListedColormap([(1.0, 1.0, 1.0, 0.0), "tab:blue", "tab:orange"])
    t0, t1 = data["extent"]
    ax.imshow(
        data["raster"].T,
        cmap=colormap,
        vmin=0,
        vmax=2,
        origin="lower",
        aspect="auto",
        interpolation="nearest",
        zorder=1,
        extent=(t0, t1 if t1 > t0 else t0 + 1e-3, 0.5, n_links + 0.5),
    )
    ax.set_yticks(range(1, n_links + 1))
    ax.tick_params(axis="y", labelsize=7)
    for label, link in zip(ax.get_yticklabels(), range(1, n_links + 1), strict=True):
        if link in data["impedance_links"]:
            label.set_fontweight("bold")
    ax.set_ylim(0.5, n_links + 0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("link number [-]")
    handles = [Patch(color="tab:blue", label="in contact")]
    if data["has_object"]:
        handles.append(Patch(color="tab:orange", label="in contact with the object"))
    handles.append(
        Patch(
            color="gold",
            alpha=0.4,
            label=f"impedance links {_links_text(data['impedance_links'])} (bold)",
        )
    )
    ax.legend(
        handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0
    )
    ax.set_title(
        f"{data['transitions']} make/break events on the impedance links",
        fontsize=9,
        loc="left",
    )


# ------------------------------------------------------ normal force (Figs. 11-12, 19-20)
def _desired_force(log: Log, time: np.ndarray, spec: MetricsSpec) -> list[tuple[str, np.ndarray]]:
    """F_d(t): the controller's logged schedule(s), else the spec's force phases."""
    logged = sorted(
        name
        for name in log
        if name.startswith("ctrl_")
        and name.endswith("_force_desired")
        and np.shape(log[name]) == time.shape
    )
    if logged:
        if len(logged) == 1:
            return [("F_d", np.asarray(log[logged[0]], dtype=float))]
        return [
            (f"F_d ({name[len('ctrl_') : -len('_force_desired')]})", np.asarray(log[name], float))
            for name in logged
        ]
    if not spec.force_phases:
        return []
    desired = np.full(time.shape, np.nan)
    for phase in spec.force_phases:
        desired[(time >= phase.t0) & (time < phase.t1)] = phase.target
    return [("F_d", desired)]


def _prepare_normal_force(log: Log, info: Info, spec: MetricsSpec) -> dict[str, Any] | None:
    time = _time(log)
    if time is None or "link_normal_force" not in log:
        return None
    forces = np.asarray(log["link_normal_force"], dtype=float)
    if not 1 <= spec.force_link <= forces.shape[1]:
        return None
    unfiltered = forces[:, spec.force_link - 1]
    window = _window_samples(time)
    sensor = None
    sensor_links = list(info.get("sensor_links") or [])
    if spec.force_link in sensor_links and "sensor_forces" in log:
        readings = np.asarray(log["sensor_forces"], dtype=float)
        column = sensor_links.index(spec.force_link)
        if readings.ndim == 2 and column < readings.shape[1]:
            sensor = readings[:, column]
    return {
        "time": time,
        "unfiltered": unfiltered,
        "filtered": moving_average(unfiltered, window),
        "window_s": window * float(np.median(np.diff(time))) if time.size > 1 else 0.0,
        "sensor": sensor,
        "desired": _desired_force(log, time, spec),
    }


def _draw_normal_force(axes: Sequence[Axes], data: dict[str, Any], spec: MetricsSpec) -> None:
    time = data["time"]
    top, bottom = axes
    if data["sensor"] is not None:
        top.plot(time, data["sensor"], color="0.6", lw=0.5, label="sensor reading (noisy)")
    top.plot(time, data["unfiltered"], color="tab:blue", lw=0.8, label="unfiltered (contact model)")
    bottom.plot(
        time,
        data["filtered"],
        color="tab:green",
        lw=1.2,
        label=f"filtered ({1e3 * data['window_s']:.0f} ms moving average)",
    )
    for ax in (top, bottom):
        for label, desired in data["desired"]:
            ax.plot(time, desired, color="black", ls="--", lw=1.0, label=label)
        ax.set_ylabel("normal force [N]")
        _legend(ax)
    peak = float(np.max(data["unfiltered"])) if data["unfiltered"].size else 0.0
    top.set_title(f"link {spec.force_link}, unfiltered: peak {peak:.1f} N", fontsize=9, loc="left")
    bottom.set_title(f"link {spec.force_link}, filtered", fontsize=9, loc="left")
    _time_axis(axes, time)


# ----------------------------------------------------------- end-effector tracking (Figs. 13-14)
def _prepare_ee_tracking(log: Log, info: Info, spec: MetricsSpec) -> TipTracking | None:
    return tip_tracking(log, info)


def _draw_ee_tracking(axes: Sequence[Axes], data: TipTracking, spec: MetricsSpec) -> None:
    top, bottom = axes
    _components(top, data.time, data.position_error, "e_p", "m")
    _components(bottom, data.time, data.velocity_error, "e_v", "m/s")
    top.set_title("position error: tip − reference", fontsize=9, loc="left")
    bottom.set_title("velocity error: tip − reference", fontsize=9, loc="left")
    for ax in axes:
        _shade(ax, spec.tracking_interval, "tracking interval")
        _legend(ax)
    _time_axis(axes, data.time)


# ------------------------------------------------------ desired joint velocities (Figs. 8, 17)
def _prepare_desired_joint_velocities(
    log: Log, info: Info, spec: MetricsSpec
) -> dict[str, Any] | None:
    time = _time(log)
    if time is None or "ctrl_reference_v" not in log:
        return None
    rates = np.asarray(log["ctrl_reference_v"], dtype=float)
    moving = np.flatnonzero(np.abs(rates).max(axis=0) > 1e-9)
    if moving.size == 0:
        return None
    return {"time": time, "rates": rates[:, moving], "joints": moving + 1}


def _draw_desired_joint_velocities(
    axes: Sequence[Axes], data: dict[str, Any], spec: MetricsSpec
) -> None:
    ax = axes[0]
    colors = matplotlib.colormaps["tab10"].colors
    styles = ("-", "--", ":")
    for column, joint in enumerate(data["joints"]):
        ax.plot(
            data["time"],
            data["rates"][:, column],
            lw=1.1,
            color=colors[column % len(colors)],
            ls=styles[(column // len(colors)) % len(styles)],
            label=f"joint {joint}",
        )
    ax.axhline(0.0, color="0.6", lw=0.5)
    _time_axis(axes, data["time"])
    ax.set_ylabel("desired joint velocity q̇_d [rad/s]")
    ax.legend(
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        ncol=1 if len(data["joints"]) <= 12 else 2,
        borderaxespad=0.0,
    )


# --------------------------------------------------------------- object position error (Fig. 21)
def _prepare_object_position_error(
    log: Log, info: Info, spec: MetricsSpec
) -> dict[str, Any] | None:
    time = _time(log)
    if time is None or "object_pose" not in log or "ctrl_object_reference" not in log:
        return None
    reference = np.asarray(log["ctrl_object_reference"], dtype=float).copy()
    # The controller logs zeros until the transport starts: no reference yet.
    unset = ~np.any(reference, axis=1)
    if unset.all():
        return None
    reference[unset] = np.nan
    error = np.asarray(log["object_pose"], dtype=float)[:, :3] - reference
    return {"time": time, "error": error}


def _draw_object_position_error(
    axes: Sequence[Axes], data: dict[str, Any], spec: MetricsSpec
) -> None:
    ax = axes[0]
    _components(ax, data["time"], data["error"], "e_o", "m")
    ax.set_title("object centre − its reference", fontsize=9, loc="left")
    _shade(ax, spec.carrying_interval, "carrying interval")
    _legend(ax)
    _time_axis(axes, data["time"])


# ------------------------------------------------------------------ object wrench (Figs. 22-23)
def _prepare_object_wrench(log: Log, info: Info, spec: MetricsSpec) -> dict[str, Any] | None:
    time = _time(log)
    if time is None or "object_contact_wrench" not in log:
        return None
    wrench = np.asarray(log["object_contact_wrench"], dtype=float)
    return {"time": time, "force": wrench[:, :3], "torque": wrench[:, 3:6]}


def _draw_object_wrench(axes: Sequence[Axes], data: dict[str, Any], spec: MetricsSpec) -> None:
    top, bottom = axes
    _components(top, data["time"], data["force"], "F", "N")
    _components(bottom, data["time"], data["torque"], "T", "N·m")
    top.set_title("sum of the contact forces on the object", fontsize=9, loc="left")
    bottom.set_title("sum of their torques about its centre", fontsize=9, loc="left")
    for ax in axes:
        _shade(ax, spec.carrying_interval, "carrying interval")
        _legend(ax)
    _time_axis(axes, data["time"])


# ---------------------------------------------------------------------- base attitude (Fig. 24)
def _prepare_base_attitude(log: Log, info: Info, spec: MetricsSpec) -> dict[str, Any] | None:
    time = _time(log)
    if time is None or "base_rpy" not in log:
        return None
    return {"time": time, "rpy_deg": np.degrees(np.asarray(log["base_rpy"], dtype=float))}


def _draw_base_attitude(axes: Sequence[Axes], data: dict[str, Any], spec: MetricsSpec) -> None:
    ax = axes[0]
    for axis, (name, color) in enumerate(zip(("roll", "pitch", "yaw"), _AXIS_COLORS, strict=True)):
        ax.plot(data["time"], data["rpy_deg"][:, axis], color=color, lw=1.0, label=name)
    ax.axhline(0.0, color="0.6", lw=0.5)
    _time_axis(axes, data["time"])
    ax.set_ylabel("base attitude [deg]")
    _legend(ax)


#: Every figure kind, in report order.
FIGURE_KINDS: tuple[FigureKind, ...] = (
    FigureKind(
        "contact_states",
        "Contact state of each link (paper Figs. 10, 18)",
        1,
        _prepare_contact_states,
        _draw_contact_states,
    ),
    FigureKind(
        "normal_force",
        "Unfiltered and filtered normal force on the force link (paper Figs. 11–12, 19–20)",
        2,
        _prepare_normal_force,
        _draw_normal_force,
    ),
    FigureKind(
        "ee_tracking",
        "End-effector position and velocity tracking errors (paper Figs. 13–14)",
        2,
        _prepare_ee_tracking,
        _draw_ee_tracking,
    ),
    FigureKind(
        "desired_joint_velocities",
        "Desired joint velocities (paper Figs. 8, 17)",
        1,
        _prepare_desired_joint_velocities,
        _draw_desired_joint_velocities,
    ),
    FigureKind(
        "object_position_error",
        "Object position error (paper Fig. 21)",
        1,
        _prepare_object_position_error,
        _draw_object_position_error,
    ),
    FigureKind(
        "object_wrench",
        "Sums of the external forces and torques on the object (paper Figs. 22–23)",
        2,
        _prepare_object_wrench,
        _draw_object_wrench,
    ),
    FigureKind(
        "base_attitude",
        "Base attitude (paper Fig. 24)",
        1,
        _prepare_base_attitude,
        _draw_base_attitude,
    ),
)


def figure_titles() -> dict[str, str]:
    """Figure name -> title (what it shows and the paper figures it mirrors)."""
    return {kind.name: kind.title for kind in FIGURE_KINDS}


def _run_name(info: Info) -> str | None:
    description = info.get("description")
    if isinstance(description, Mapping):
        name = description.get("name") or description.get("scenario")
        return str(name) if name else None
    return None


def _save(figure: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)
    return path


def make_figures(log: Log, info: Info, spec: MetricsSpec, out_dir: Path) -> dict[str, Path]:
    """Write one PNG per figure kind the run has data for.

    Args:
        log: The run's channels (``RunRecord.log``).
        info: Its ``run.json`` contents (``RunRecord.info``).
        spec: What the metrics refer to (force link, impedance links, intervals, F_d).
        out_dir: Folder of the PNGs (created if needed).

    Returns:
        Figure name -> written ``<out_dir>/<name>.png``, in :data:`FIGURE_KINDS` order; kinds
        without data are absent.
    """
    out_dir = Path(out_dir)
    name = _run_name(info)
    written: dict[str, Path] = {}
    for kind in FIGURE_KINDS:
        data = kind.prepare(log, info, spec)
        if data is None:
            continue
        figure = Figure(
            figsize=(_WIDTH_IN, 1.0 + _PANEL_HEIGHT_IN * kind.panels), layout="constrained"
        )
        first = figure.add_subplot(kind.panels, 1, 1)
        axes = [first] + [
            figure.add_subplot(kind.panels, 1, row + 1, sharex=first)
            for row in range(1, kind.panels)
        ]
        kind.draw(axes, data, spec)
        figure.suptitle(kind.title if name is None else f"{kind.title} — {name}", fontsize=11)
        written[kind.name] = _save(figure, out_dir / f"{kind.name}.png")
    return written


def _share_limits(grid: Sequence[Sequence[Axes]]) -> None:
    """One time range for every panel and one value range per row, across the columns.

    Set once after drawing: cheaper than Matplotlib's shared axes, whose autoscaling
    re-reads every sibling's artists at each layout pass.
    """
    x_limits = [ax.get_xlim() for axes in grid for ax in axes]
    x_range = (min(lo for lo, _ in x_limits), max(hi for _, hi in x_limits))
    for row in zip(*grid, strict=True):
        y_limits = [ax.get_ylim() for ax in row]
        y_range = (min(lo for lo, _ in y_limits), max(hi for _, hi in y_limits))
        for ax in row:
            ax.set_xlim(x_range)
            ax.set_ylim(y_range)


def _split_runs(runs: Mapping[str, tuple[Log, Info]]) -> tuple[tuple[Log, Info], tuple[Log, Info]]:
    if len(runs) != 2:
        raise InvalidParameterError(
            "runs", list(runs), "exactly two runs by arm, (a) first, e.g. no_impedance, impedance"
        )
    first, second = runs.values()
    return first, second


def make_comparison_figures(
    runs: Mapping[str, tuple[Log, Info]],
    spec: MetricsSpec,
    out_dir: Path,
    captions: tuple[str, str] = (CAPTION_WITHOUT, CAPTION_WITH),
) -> dict[str, Path]:
    """Side-by-side figures of two runs, as the paper lays out without and with impedance.

    Each figure has two columns with the same axis limits, captioned (default
    :data:`CAPTION_WITHOUT` and :data:`CAPTION_WITH`); a kind is drawn only when both runs
    have its data.

    Args:
        runs: The two runs by arm, column (a) first: ``{"no_impedance": (log, info),
            "impedance": (log, info)}`` or ``{"paper": ..., "qp": ...}``.
        spec: What the metrics refer to (shared by both runs).
        out_dir: Folder of the PNGs (created if needed).
        captions: Column captions of runs (a) and (b).

    Returns:
        Figure name -> written ``<out_dir>/<name>_comparison.png``.

    Raises:
        InvalidParameterError: if ``runs`` does not hold exactly two runs.
    """
    out_dir = Path(out_dir)
    columns = _split_runs(runs)
    written: dict[str, Path] = {}
    for kind in FIGURE_KINDS:
        data = [kind.prepare(log, info, spec) for log, info in columns]
        if any(d is None for d in data):
            continue
        figure = Figure(
            figsize=(2.0 * _WIDTH_IN, 1.4 + _PANEL_HEIGHT_IN * kind.panels), layout="constrained"
        )
        subfigures = figure.subfigures(1, 2, wspace=0.02)
        grid: list[list[Axes]] = []
        for subfigure, caption, column in zip(subfigures, captions, data, strict=True):
            axes = [subfigure.add_subplot(kind.panels, 1, row + 1) for row in range(kind.panels)]
            kind.draw(axes, column, spec)
            subfigure.supxlabel(caption, fontsize=11, fontweight="bold")
            grid.append(axes)
        _share_limits(grid)
        figure.suptitle(kind.title, fontsize=12)
        written[kind.name] = _save(figure, out_dir / f"{kind.name}_comparison.png")
    return written
