"""The bench's fields section (reported): the targets of :mod:`.fields`' figures and its lines of
the page."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tractor_sil.study.bench.common import figure
from tractor_sil.study.bench.fields import K_TURN_HEADLAND

TARGET_PLANNED_COVERAGE = 99.9  # [%]
TARGET_RTK_SWATH_MAX = 0.025  # [m]
TARGET_RTK_TURN_MAX = 0.10  # [m]
TARGET_RTK_COVERED = 99.5  # [%]
TARGET_RTK_LARGEST_SKIP = 0.1  # [m^2]
TARGET_FIELD_SWATH_MAX = 0.10  # [m]
TARGET_FIELD_COVERED = 99.0  # [%]
TARGET_PLAN_60HA_S = 10.0  # [s]
TARGET_FIELD_RTF = 300.0
TARGET_RTK_K_TURN_MAX = 0.15  # [m] every K-turn's forward and reverse parts, improved under rtk
TARGET_FIELD_K_TURN_MAX = 0.30  # [m] improved under field


def field_targets(section: dict[str, Any], target: Callable[..., Any]) -> list[Any]:
    """The targets of the fields section, as ``target(name, value, limit, met)``."""
    out = []
    plans = section["plans"]
    outside = sum(p["outside"] for p in plans)
    out.append(target("fields: turns of the example plans outside the boundary or touching obstacles", float(outside), "0", outside == 0))
    worst = min(p["planned_covered_pct"] for p in plans)
    out.append(target("fields: planned coverage of the workable area (worst example)", worst,
                      f">= {TARGET_PLANNED_COVERAGE} %", worst >= TARGET_PLANNED_COVERAGE))
    for row in section["tracking"]:
        if row["controller"] != "improved":
            continue
        where = f"fields: rectangle, improved, {row['realism']}"
        if row["realism"] == "rtk":
            out.append(target(f"{where}: max swath cross-track", row["swath_max"], f"<= {TARGET_RTK_SWATH_MAX} m",
                              row["swath_max"] <= TARGET_RTK_SWATH_MAX))
            out.append(target(f"{where}: max turn path error", row["turn_max"], f"<= {TARGET_RTK_TURN_MAX} m",
                              row["turn_max"] <= TARGET_RTK_TURN_MAX))
            out.append(target(f"{where}: covered", row["covered_pct"], f">= {TARGET_RTK_COVERED} %",
                              row["covered_pct"] >= TARGET_RTK_COVERED))
            out.append(target(f"{where}: largest skip", row["largest_skip_m2"], f"<= {TARGET_RTK_LARGEST_SKIP} m^2",
                              row["largest_skip_m2"] <= TARGET_RTK_LARGEST_SKIP))
            out.append(target(f"{where}: goal reached", float(row["reached_goal"]), "1", bool(row["reached_goal"])))
        else:
            out.append(target(f"{where}: max swath cross-track", row["swath_max"], f"<= {TARGET_FIELD_SWATH_MAX} m",
                              row["swath_max"] <= TARGET_FIELD_SWATH_MAX))
            out.append(target(f"{where}: covered", row["covered_pct"], f">= {TARGET_FIELD_COVERED} %",
                              row["covered_pct"] >= TARGET_FIELD_COVERED))
    out += _k_turn_targets(section, target)
    wall = section["planning"]["wall_s"]
    out.append(target("fields: planning a 60 ha field, auto angle", wall, f"<= {TARGET_PLAN_60HA_S:g} s", wall <= TARGET_PLAN_60HA_S))
    if section.get("long_run"):
        rtf = section["long_run"]["rtf"]
        out.append(target("fields: ~30 min field run, unrecorded RTF", rtf, f">= {TARGET_FIELD_RTF:g}x", rtf >= TARGET_FIELD_RTF))
    return out


def _k_turn_targets(section: dict[str, Any], target: Callable[..., Any]) -> list[Any]:
    """The K-turns': planned inside the boundary (forward turns refused), driven by the improved mode."""
    out = []
    if section.get("k_turns"):
        k = section["k_turns"]["k_turn"]
        fits = k["outside"] == 0 and k["kinds"] == ["k_turn"] and bool(k["forward_refused"])
        out.append(target(f"fields: rectangle, {K_TURN_HEADLAND:g} m headland: K-turns outside the boundary "
                          "(forward turns refused)", float(k["outside"]), "0", fits))
    for row in section.get("k_turn_tracking") or []:
        if row["controller"] != "improved":
            continue
        where = f"fields: rectangle K-turns, improved, {row['realism']}"
        if row["realism"] == "rtk":
            for part in ("forward", "reverse"):
                value = row[f"turn_{part}_max"]
                out.append(target(f"{where}: max turn path error, {part} parts", value, f"<= {TARGET_RTK_K_TURN_MAX} m",
                                  value is not None and value <= TARGET_RTK_K_TURN_MAX))
            out.append(target(f"{where}: max swath cross-track", row["swath_max"], f"<= {TARGET_RTK_SWATH_MAX} m",
                              row["swath_max"] <= TARGET_RTK_SWATH_MAX))
            out.append(target(f"{where}: cusps stuck", float(row["stuck"]), "0", row["stuck"] == 0))
        else:
            out.append(target(f"{where}: max turn path error", row["turn_max"], f"<= {TARGET_FIELD_K_TURN_MAX} m",
                              row["turn_max"] <= TARGET_FIELD_K_TURN_MAX))
        out.append(target(f"{where}: goal reached", float(row["reached_goal"]), "1", bool(row["reached_goal"])))
    return out


def markdown_lines(section: dict[str, Any]) -> list[str]:
    lines = ["", "## Fields (`tractor-sil plan`, docs/fields.md)", "",
             "| field | swaths | turns | outside | headland [m] | angle [deg] | planned coverage [%] | planned time [s] |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {p['field']} | {p['swaths']} | {p['turns']} | {p['outside']} | {p['headland_m']:.2f} | "
              f"{p['angle_deg']:.0f} | {p['planned_covered_pct']:.3f} | {p['planned_time_s']:.0f} |" for p in section["plans"]]
    if section.get("headland_passes"):
        lines += ["", "Headland passes (after the swaths, or first: before them; the corners beyond the outermost "
                  "pass are not worked):", "",
                  "| field | passes | order | headland [m] | forward loops | corner gaps [m^2] | planned coverage incl. the ring [%] |",
                  "|---|---|---|---|---|---|---|"]
        lines += [f"| {h['field']} | {h['passes']} | {h.get('order', 'after')} | {h['headland_m']:.2f} | {h['loops']} | "
                  f"{h['corner_gaps_m2']:.1f} | {h['planned_covered_pct']:.3f} |" for h in section["headland_passes"]]
    lines += ["", "Rectangle, 3 m implement, 0.05 m overlap, seed 1; errors of the true tractor [m]:", "",
              "| realism | controller | swath max | swath RMS | turn max | pass-to-pass max | covered [%] | largest skip [m^2] | efficiency | goal |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['realism']} | {r['controller']} | {figure(r['swath_max'])} | {figure(r['swath_rms'])} | {figure(r['turn_max'])} | "
              f"{figure(r['pass_to_pass_max'])} | {figure(r['covered_pct'], 3)} | {figure(r['largest_skip_m2'], 3)} | "
              f"{figure(r['field_efficiency'], 3)} | {'yes' if r['reached_goal'] else 'no'} |" for r in section["tracking"]]
    lines += _k_turn_lines(section)
    p = section["planning"]
    lines += ["", f"Planning a {p['area_ha']:.0f} ha field with auto angle and headland: {p['wall_s']:.2f} s ({p['swaths']} swaths)."]
    if section.get("long_run"):
        r = section["long_run"]
        lines.append(f"A {r['sim_time_s']:.0f} s field run, unrecorded, best of {r.get('repeats', 1)}: {r['rtf']:.0f}x real time"
                     + (f" (set-up of {r['setup_s']:.2f} s not counted)." if r.get("setup_s") is not None else "."))
    return lines


def _k_turn_lines(section: dict[str, Any]) -> list[str]:
    """The K-turns planned against the forward turns, and their table driven."""
    lines: list[str] = []
    if section.get("k_turns"):
        k, w = section["k_turns"]["k_turn"], section["k_turns"]["forward"]
        lines += ["", f"Rectangle with a {k['headland_m']:g} m headland (no forward turn fits), reverse allowed: "
                  f"{k['turns']} K-turns of {k['turn_time_s']:.1f} s, {k['turn_length_m']:.1f} m "
                  f"({k['reverse_m']:.1f} m reverse, {k['cusps_per_turn']:.0f} cusps, {k['cusp_stop_s']:.1f} s stopped), "
                  f"against forward omega turns of {w['turn_time_s']:.1f} s, {w['turn_length_m']:.1f} m in a "
                  f"{w['headland_m']:.2f} m headland; planned task {k['planned_time_s']:.0f} s vs {w['planned_time_s']:.0f} s."]
        if k.get("turn_time_s_by_reverse_speed"):  # reverse at the turn speed above; slower reverse legs
            lines[-1] += " A K-turn with its reverse leg at " + ", ".join(
                f"{v} m/s: {t:.1f} s" for v, t in k["turn_time_s_by_reverse_speed"].items()) + "."
    if section.get("k_turn_tracking"):
        lines += ["", f"The K-turn plan ({K_TURN_HEADLAND:g} m headland) driven, seed 1; path errors of the true rear axle [m]:", "",
                  "| realism | controller | turn max forward | turn max reverse | swath max | cusps | stuck | stopped per turn [s] | turn [s] | goal |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {r['realism']} | {r['controller']} | {figure(r['turn_forward_max'])} | {figure(r['turn_reverse_max'])} | "
                  f"{figure(r['swath_max'])} | {r['cusps']} | {r['stuck']} | {figure(r['cusp_stop_s'], 1)} | {figure(r['turn_time_s'], 1)} | "
                  f"{'yes' if r['reached_goal'] else 'no'} |" for r in section["k_turn_tracking"]]
    return lines


def field_page(section: dict[str, Any] | None) -> list[str]:
    """:func:`markdown_lines` on the bench's page; none for a result without the section."""
    return markdown_lines(section) if section else []
