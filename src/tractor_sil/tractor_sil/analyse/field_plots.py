"""Figures of a field: the plan (plan.png), the covered field (field.png) and the per-swath and
per-turn errors (swaths.png)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tractor_sil.analyse.plots import DPI, _pyplot, decimate


def _covered_patch(part: Any, **style: Any) -> Any:
    """A matplotlib patch of a polygon with holes (exterior counter-clockwise, holes clockwise:
    the nonzero fill rule leaves the holes empty)."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath
    from shapely.geometry.polygon import orient

    part = orient(part, 1.0)
    rings = [np.asarray(part.exterior.coords)] + [np.asarray(r.coords) for r in part.interiors]
    return PathPatch(MplPath.make_compound_path(*[MplPath(r) for r in rings]), **style)


def _outline(ax: Any, polygon: Any, label: str | None = None, **style: Any) -> None:
    for part in getattr(polygon, "geoms", [polygon]):
        if part.is_empty:
            continue
        for ring in [part.exterior, *part.interiors]:
            ax.plot(*ring.xy, label=label, **style)
            label = None  # one legend entry


def _field_axes(field: dict[str, Any], title: str) -> tuple[Any, Any]:
    import shapely
    from shapely.geometry import Polygon

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(11, 7))
    boundary = Polygon(field["boundary"])
    _outline(ax, boundary, color="black", lw=1.5, label="boundary")
    for k, obstacle in enumerate(field.get("obstacles") or []):
        ax.fill(*Polygon(obstacle).exterior.xy, color="0.4", label="obstacle" if k == 0 else None, zorder=3)
    _outline(ax, shapely.from_wkt(field["workable_wkt"]), color="tab:green", lw=0.8, ls="--", label="headland edge")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    return fig, ax


def _planned(ax: Any, segments: list[Any]) -> None:
    for kind, color, label in (("swath", "tab:blue", "swaths"), ("turn", "tab:orange", "turns"),
                               ("transition", "tab:purple", "transitions"), ("headland", "tab:brown", "headland passes")):
        first = first_reverse = True
        for segment in segments:
            if segment.kind == kind:
                rows = segment.sample(0.5 if segment.k0 == segment.k1 == 0.0 else 0.1)
                if getattr(segment, "direction", 1) < 0:  # reversing: dashed
                    ax.plot(rows[:, 0], rows[:, 1], color=color, lw=0.8, ls="--",
                            label=f"{label} (reverse)" if first_reverse else None)
                    first_reverse = False
                    continue
                ax.plot(rows[:, 0], rows[:, 1], color=color, lw=0.8, label=label if first else None)
                first = False


def plot_plan(plan: Any, path: Path) -> Path:
    from tractor_path_planner.plan_files import field_block

    fig, ax = _field_axes(field_block(plan), f"{plan.field.name}: {len(plan.swaths)} swaths, {plan.n_turns} turns, "
                                            f"headland {plan.headland_width:.2f} m")
    _planned(ax, plan.segments)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def plot_field(field: dict[str, Any], segments: list[Any], track: np.ndarray, skips: Any, path: Path,
               covered: Any = None, title: str = "") -> Path:
    fig, ax = _field_axes(field, title)
    first = True
    for part in getattr(covered, "geoms", [covered]) if covered is not None else []:
        if not part.is_empty and part.area > 0.0:
            ax.add_patch(_covered_patch(part, facecolor="tab:green", alpha=0.25, lw=0, label="covered" if first else None))
            first = False
    _planned(ax, segments)
    x, y = decimate(track[:, 0], track[:, 1], limit=20000)
    ax.plot(x, y, color="black", lw=0.5, alpha=0.7, label="true track")
    first = True
    for skip in getattr(skips, "geoms", [skips]):
        if not skip.is_empty and skip.area > 0.0:
            ax.fill(*skip.exterior.xy, color="red", label="skips" if first else None)
            first = False
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def plot_swaths(figures: dict[str, Any], path: Path, title: str) -> Path:
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6))
    swaths = figures["swaths"]
    index = [s["index"] for s in swaths]
    top.bar(index, [1000 * (s["max"] or 0) for s in swaths], color="tab:blue", label="max")
    top.bar(index, [1000 * (s["p95"] or 0) for s in swaths], color="tab:cyan", width=0.5, label="p95")
    top.set_ylabel("cross-track [mm]")
    top.set_xlabel("swath")
    top.legend(fontsize=8)
    top.set_title(title)
    turns = figures["turns"]
    bottom.bar([t["index"] for t in turns], [1000 * (t["max_path_error"] or 0) for t in turns], color="tab:orange")
    bottom.set_ylabel("turn max path error [mm]")
    bottom.set_xlabel("turn")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
