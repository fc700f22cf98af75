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
    """The plan's segments by kind, reversing dashed: one line per kind and direction, the
    segments apart by a NaN row (a field's thousands of segments as a few artists, not one each)."""
    for kind, color, label in (("swath", "tab:blue", "swaths"), ("turn", "tab:orange", "turns"),
                               ("transition", "tab:purple", "transitions"), ("headland", "tab:brown", "headland passes")):
        drawn: dict[int, list[np.ndarray]] = {1: [], -1: []}
        for segment in segments:
            if segment.kind == kind:
                rows = segment.sample(0.5 if segment.k0 == segment.k1 == 0.0 else 0.1)[:, :2]
                drawn[-1 if getattr(segment, "direction", 1) < 0 else 1] += [rows, np.full((1, 2), np.nan)]
        for direction, style, name in ((1, "-", label), (-1, "--", f"{label} (reverse)")):
            if drawn[direction]:
                rows = np.concatenate(drawn[direction][:-1])
                ax.plot(rows[:, 0], rows[:, 1], color=color, lw=0.8, ls=style, label=name)


def _scale_and_north(ax: Any) -> None:
    """A scale bar (a round length near a fifth of the view) and a north arrow (the frame's y is
    north: REP-103's ENU), so a plan reads without its axes."""
    from matplotlib.offsetbox import AnchoredText
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    x0, x1 = ax.get_xlim()
    span = 0.2 * (x1 - x0)
    length = max(b * 10 ** e for e in range(-1, 6) for b in (1, 2, 5) if b * 10 ** e <= span)
    ax.add_artist(AnchoredSizeBar(ax.transData, length, f"{length:g} m", "lower right", pad=0.4, frameon=False,
                                  size_vertical=0.004 * (x1 - x0)))
    ax.add_artist(AnchoredText("N\n\u2191", loc="upper right", frameon=False, prop={"fontsize": 12, "ha": "center"}))


def _travel(ax: Any, segments: list[Any], every: int) -> None:
    """Where the plan starts and ends, and which way the tractor drives every ``every``-th swath."""
    # a swath's first segment (a curved swath has many, of one index)
    swaths = [s for k, s in enumerate(segments) if s.kind == "swath"
              and not (k > 0 and segments[k - 1].kind == "swath" and segments[k - 1].index == s.index)]
    for swath in swaths[::every]:
        x, y = (float(v) for v in swath.position(np.array(0.5 * swath.length)))
        step = 0.08 * swath.length
        ax.annotate("", xy=(x + step * np.cos(swath.yaw), y + step * np.sin(swath.yaw)), xytext=(x, y),
                    arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 1.0}, zorder=4)
    start, end = segments[0], segments[-1].end()
    ax.plot(start.x, start.y, marker="o", color="tab:green", ms=8, ls="", label="start", zorder=5)
    ax.plot(end[0], end[1], marker="s", color="tab:red", ms=8, ls="", label="end", zorder=5)


def _turn_inset(ax: Any, plan: Any) -> None:
    """A zoom on one turn (the first K-turn, else the first turn): at field scale a turn is a speck."""
    turns = [m for m in plan.manoeuvres if m.kind == "k_turn"] or [m for m in plan.manoeuvres if m.kind in ("U", "omega")]
    if not turns:
        return
    turn = turns[0]
    rows = np.concatenate([s.sample(0.05)[:, :2] for s in turn.segments])
    pad = max(2.0, 0.3 * float(np.ptp(rows, axis=0).max()))
    inset = ax.inset_axes((0.02, 0.02, 0.3, 0.3))
    own = {id(s) for s in turn.segments}
    x0, y0 = rows.min(axis=0) - pad
    x1, y1 = rows.max(axis=0) + pad

    def near(segment: Any) -> bool:  # a curved swath's clothoids: only those in the zoom
        if segment.k0 == segment.k1 == 0.0:
            return True
        return any(x0 <= x <= x1 and y0 <= y <= y1 for x, y in ((segment.x, segment.y), segment.end()[:2]))

    for segment in (s for s in plan.segments if (s.index in (turn.after_swath, turn.after_swath + 1) and near(s))
                    or id(s) in own):
        drawn = segment.sample(0.05)
        inset.plot(drawn[:, 0], drawn[:, 1], color="tab:orange" if id(segment) in own else "tab:blue", lw=1.0,
                   ls="--" if getattr(segment, "direction", 1) < 0 else "-")
    inset.set_xlim(rows[:, 0].min() - pad, rows[:, 0].max() + pad)
    inset.set_ylim(rows[:, 1].min() - pad, rows[:, 1].max() + pad)
    inset.set_aspect("equal")
    inset.set_title(f"turn {turn.index} ({turn.kind})", fontsize=7)
    inset.tick_params(labelsize=6)
    ax.indicate_inset_zoom(inset, edgecolor="0.3")


def plot_plan(plan: Any, path: Path) -> Path:
    from tractor_path_planner.plan_files import field_block

    fig, ax = _field_axes(field_block(plan), f"{plan.field.name}: {len(plan.swaths)} swaths, {plan.n_turns} turns, "
                                            f"headland {plan.headland_width:.2f} m")
    _planned(ax, plan.segments)
    _travel(ax, plan.segments, every=max(1, len(plan.swaths) // 12) | 1)  # odd: both directions show
    _scale_and_north(ax)
    _turn_inset(ax, plan)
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
