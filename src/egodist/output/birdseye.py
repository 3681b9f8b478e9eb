"""Bird's-eye view of a Scene (matplotlib, Agg): robot, its field of view and Hall's proxemic
zones around it, people as oriented markers, groups with their o-spaces, centres, ids (the JSON's
``group_id``) and join spots, and a legend saying which mark is which. Forward (REP 103 +x) points
up the page, left (+y) to the left, as a robot's map is usually drawn."""

from __future__ import annotations

import io
import math
import os

from egodist.safe_output import atomic_write_bytes
from egodist.scene.build import Scene
from egodist.scene.proxemics import ZONES

COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf"]


def _pt(x, y):
    """Floor (x forward, y left) -> plot (right, up)."""
    return -y, x


def plot_scene(scene: Scene, title: str | None = None):
    """A matplotlib Figure of the scene (Agg canvas; nothing is shown)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch, Wedge

    fig = Figure(figsize=(6.4, 6.4), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    xs = [p.position[0] for p in scene.people] or [3.0]
    reach = max(4.0, max(xs) + 1.0)
    side = max(2.0, *(abs(p.position[1]) + 1.0 for p in scene.people)) if scene.people else 2.0
    # Field of view.
    if scene.hfov_deg:
        half = scene.hfov_deg / 2
        ax.add_patch(Wedge((0, 0), reach, 90 - half, 90 + half, color="#cccccc", alpha=0.35, lw=0))
    # Hall's zones around the robot (intimate, personal, social; public beyond).
    for name, upper in ZONES:
        if math.isfinite(upper):
            ax.add_patch(Circle((0, 0), upper, fill=False, ls=":", color="#8888aa", lw=0.8))
            ax.annotate(name, (upper * math.cos(math.radians(60)), upper * math.sin(math.radians(60))),
                        fontsize=6, color="#8888aa")
    ax.plot([0], [0], marker=(3, 0, 0), ms=16, color="k")
    ax.annotate("robot", (0, 0), xytext=(6, -12), textcoords="offset points", fontsize=8)

    def colour(g: int, gid: int | None) -> str:
        return COLOURS[(gid if gid is not None else g) % len(COLOURS)]  # by stable id: same colour every frame

    for g in scene.groups:
        col = colour(g.index, g.group_id)
        ax.add_patch(Circle(_pt(*g.centre), g.radius_m, fill=False, ls="--", color=col, lw=1.2))
        ax.plot(*_pt(*g.centre), marker="+", color=col, ms=8)
        label = f"G{g.group_id if g.group_id is not None else g.index}"
        ax.annotate(label, _pt(*g.centre), xytext=(4, 4), textcoords="offset points", fontsize=8, color=col,
                    weight="bold")
        if g.join_spot is not None:
            ax.plot(*_pt(*g.join_spot), marker="*", color=col, ms=12, mec="k", mew=0.5)
    for p in scene.people:
        col = colour(p.group, p.group_id) if p.group >= 0 else "#555555"
        x, y = _pt(p.position[0], p.position[1])
        ax.add_patch(Circle((x, y), 0.14, color=col, alpha=0.85, lw=0))
        if p.body_yaw_deg is not None:
            t = math.radians(p.body_yaw_deg)
            dx, dy = _pt(0.5 * math.cos(t), 0.5 * math.sin(t))
            ax.annotate("", xy=(x + dx, y + dy), xytext=(x, y),
                        arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.2,
                                    "alpha": 0.4 + 0.6 * (p.body_confidence or 0)})
        ax.annotate(f"#{p.id}\nfloor {p.distance_m:.1f} m", (x, y), xytext=(8, 6), textcoords="offset points",
                    fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlim(-side, side)
    ax.set_ylim(-0.8, reach + 0.3)
    # Ticks show REP 103 y (positive to the left), although the page's right is -y.
    ax.xaxis.set_major_formatter(lambda v, _pos: f"{-v + 0.0:g}")
    ax.set_xlabel("y (m), + = left")
    ax.set_ylabel("x forward (m)")
    ax.grid(True, alpha=0.3)
    ax.set_title(title or f"{len(scene.people)} people, {len(scene.groups)} groups", fontsize=9)
    handles = [
        Line2D([], [], marker="o", ls="", color="#555555", ms=8, label="person (#id, floor distance)"),
        Line2D([], [], marker=r"$\rightarrow$", ls="", color="k", ms=10, label="body orientation"),
        Line2D([], [], ls="--", color=COLOURS[0], label="group o-space (G = group_id)"),
        Line2D([], [], marker="+", ls="", color=COLOURS[0], ms=8, label="o-space centre"),
        Line2D([], [], marker="*", ls="", color=COLOURS[0], mec="k", mew=0.5, ms=11, label="join spot"),
        Patch(color="#cccccc", alpha=0.35, label="field of view"),
        Line2D([], [], ls=":", color="#8888aa", label="Hall's zones (robot)"),
    ]
    ax.legend(handles=handles, loc="lower right", fontsize=6, framealpha=0.85)
    # the annotated image shows depth along the optical axis; this plot the distance along the floor
    fig.text(0.01, 0.01, "#: person (as in the records and the annotated image); floor distance from the robot, m",
             fontsize=7, color="#555555")
    return fig


def save_scene_plot(scene: Scene, path: str | os.PathLike, title: str | None = None) -> None:
    """Write the bird's-eye PNG atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = plot_scene(scene, title)
    FigureCanvasAgg(fig)  # its own Agg canvas: no backend switch, no pyplot state
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())


__all__ = ["plot_scene", "save_scene_plot"]
