"""The multi-level experiment's numbers over seeds, its figures and its report section.

Every number in the prose comes from the results dict (the one results.json holds).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from varauto.control.patterns import Pattern
from varauto.experiments import plots
from varauto.experiments.common import t_band, t_interval
from varauto.experiments.report_text import num, pct, route, table
from varauto.rendering.scene import map_scene

STAGES = "before the user, after the subgoal phase, after joystick repetitions 1..R"


def _band(rows: np.ndarray) -> dict[str, list[float]]:
    mean, lo, hi = t_band(rows)
    return {"mean": mean.tolist(), "lo": lo.tolist(), "hi": hi.tolist()}


def _ci(values: Sequence[float]) -> tuple[float, list[float]]:
    mean, lo, hi = t_interval(values)
    return mean, [lo, hi]


def summarise(joystick: Sequence[Any], subgoals: Sequence[Any]) -> dict[str, Any]:
    """One map's figures over seeds: the joystick runs and the subgoal-only runs (same seeds)."""
    joy = np.array([[p["duration_s"] for p in r.plans] for r in joystick])
    sub = np.array([[p["duration_s"] for p in r.plans] for r in subgoals])
    fall, fall_ci = _ci(joy[:, 1] - joy[:, -1])
    gain, gain_ci = _ci(sub[:, -1] - joy[:, -1])
    steered = [s for r in joystick for s in r.steered]
    reached = [s for r in joystick for s in r.steered if s["reached"]]
    reps = joy.shape[1] - 2
    per_rep = [sum(s["repetition"] == k for s in steered) / len(joystick)
               for k in range(1, reps + 1)]
    final = Counter(leg["pattern"] for r in joystick for leg in r.plans[-1]["legs"])
    graph = joystick[0].world.graph
    avoid = joystick[0].avoid
    return {
        "seeds": len(joystick),
        "stages": STAGES,
        "durations_s": _band(joy),
        "durations_subgoals_only_s": _band(sub),
        "user_best_s": _ci([r.user.best_duration() for r in joystick])[0],
        "before_s": float(joy[:, 1].mean()), "after_s": float(joy[:, -1].mean()),
        "fall_s": fall, "fall_ci95": fall_ci,
        "fell_fraction": float(np.mean(joy[:, -1] < joy[:, 1] - 1e-9)),
        "gain_over_subgoals_only_s": gain, "gain_ci95": gain_ci,
        "gain_s_per_stage": _band(sub - joy),
        "route_changed_fraction": float(np.mean([r.plans[1]["states"] != r.plans[-1]["states"]
                                                 for r in joystick])),
        "steered_legs": len(steered), "steered_per_repetition": per_rep,
        "steers_abandoned": len(steered) - len(reached),
        "refused_steps": sum(s["refused_steps"] for s in reached),
        "unsafe_steered_legs": sum(s["unsafe"] for s in reached),
        "steered_over_pattern_time": float(np.mean([s["time_s"] / s["pattern_time_s"]
                                                    for s in reached])) if reached else None,
        "steered_closest_is_users_way": float(np.mean([s["closest"] == s["way"]
                                                       for s in reached])) if reached else None,
        "final_route_patterns": {p.value: final.get(p.value, 0) for p in Pattern},
        "discourage_commands": sum(r.discouraged for r in joystick),
        "avoids_discouraged_after": None if avoid is None else float(np.mean(
            [avoid.v not in r.plans[-1]["states"] for r in joystick])),
        "via_points": graph.n_states, "controllers": int(graph.admissible.sum()),
        "legs_with_two_segment": sum(Pattern.TWO_SEGMENT in by for by in
                                     joystick[0].world.supervisor.motions.values()),
    }


def example(run: Any, names: Callable[[Any, list[int]], list[str]]) -> dict[str, Any]:
    """Seed 0 of the first map in detail: routes and patterns before and after."""
    graph = run.world.graph

    def public(p: dict[str, Any]) -> dict[str, Any]:
        return {"route": names(graph, p["states"]), "duration_s": p["duration_s"],
                "patterns": {f"{a} -> {b}": leg["pattern"] for leg in p["legs"]
                             for a, b in [leg["leg"]]}}

    return {"map": run.world.grid.name, "before": public(run.plans[0]),
            "after_subgoals": public(run.plans[1]), "after": public(run.plans[-1]),
            "steered": [{k: v for k, v in s.items() if k != "points"} for s in run.steered]}


def figures(out: Path, per_map: dict[str, dict[str, Any]], run: Any) -> list[tuple[str, str]]:
    """The lab before and after (seed 0), and the durations per repetition on every map."""
    world, sup = run.world, run.world.supervisor

    def scene(p: dict[str, Any], title: str, extra: list[dict[str, Any]]) -> dict[str, Any]:
        paths = [{"points": sup.motion(*leg["leg"], Pattern(leg["pattern"])).path.points,
                  "style": "path" if leg["pattern"] != "harmonic" else "planned"}
                 for leg in p["legs"]]
        avoid = [world.graph.names[run.avoid.v]] if run.avoid is not None else []
        return map_scene(world.grid, paths=paths + extra, highlight=avoid, title=title)

    user = [{"points": s["points"], "style": "user"} for s in run.steered if s["reached"]]
    plots.map_panels([scene(run.plans[0], "before: route, harmonic motions (dashed)", []),
                      scene(run.plans[-1], "after: route and patterns (solid), joystick "
                                           "paths (purple)", user)], out / "fig9_lab.png")
    fig = plots.figure(4.0 * len(per_map), 6.0)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.09, hspace=0.35, wspace=0.25)
    for i, (name, m) in enumerate(per_map.items()):
        _durations(fig.add_subplot(2, len(per_map), i + 1), name, m)
        _gain(fig.add_subplot(2, len(per_map), len(per_map) + i + 1), m)
    plots.save(fig, out / "fig9_duration.png")
    return [("fig9_lab.png", "Fig. 9: the lab with via points; route and movement patterns "
                             "before (left) and after (right), seed 0"),
            ("fig9_duration.png", "Task duration per repetition, mean and 95% t-band over "
                                  "seeds (top; y from 0), and the time the joystick saved "
                                  "against the subgoal-only runs (bottom; y from 0 or below)")]


def _ticks(ax: Any, n: int) -> None:
    ax.set_xticks(range(n), ["before", "sub"] + [str(k) for k in range(1, n - 1)], fontsize=7)
    ax.set_xlabel("repetition (sub = subgoals only)", fontsize=8)
    ax.grid(alpha=0.3)


def _durations(ax: Any, name: str, m: dict[str, Any]) -> None:
    for key, label, colour in (("durations_subgoals_only_s", "subgoals only", plots.GREY),
                               ("durations_s", "subgoals + joystick", "#1f77b4")):
        band = m[key]
        x = np.arange(len(band["mean"]))
        ax.plot(x, band["mean"], color=colour, lw=1.5, label=label)
        ax.fill_between(x, band["lo"], band["hi"], color=colour, alpha=0.15, lw=0)
    ax.axhline(m["user_best_s"], color="#9467bd", ls="--", lw=1, label="user's fastest way")
    ax.set_ylim(0, max(m["durations_subgoals_only_s"]["hi"] + m["durations_s"]["hi"]) * 1.1)
    _ticks(ax, len(m["durations_s"]["mean"]))
    ax.set_title(f"{name}: task duration [s]", fontsize=9)
    ax.legend(fontsize=6, loc="lower left")


def _gain(ax: Any, m: dict[str, Any]) -> None:
    band = m["gain_s_per_stage"]
    x = np.arange(len(band["mean"]))
    ax.plot(x, band["mean"], color="#1f77b4", lw=1.5)
    ax.fill_between(x, band["lo"], band["hi"], color="#1f77b4", alpha=0.15, lw=0)
    ax.set_ylim(min(0.0, min(band["lo"])) * 1.1, max(1e-3, max(band["hi"])) * 1.15)
    ax.axhline(0.0, color=plots.BLACK, lw=0.8)
    _ticks(ax, len(band["mean"]))
    ax.set_title("saved by the joystick [s]", fontsize=9)


def markdown(r: dict[str, Any]) -> str:
    """The report section: setup, the table over maps, and the paper beside this run."""
    rows = []
    for name, m in r["maps"].items():
        lo, hi = m["fall_ci95"]
        glo, ghi = m["gain_ci95"]
        rows.append([f"`{name}`", f"{m['via_points']} / {m['controllers']} / "
                     f"{m['legs_with_two_segment']}", num(m["before_s"]), num(m["after_s"]),
                     f"{num(m['fall_s'])} [{num(lo)}, {num(hi)}]", pct(m["fell_fraction"]),
                     f"{num(m['gain_over_subgoals_only_s'])} [{num(glo)}, {num(ghi)}]",
                     num(m["user_best_s"]), pct(m["route_changed_fraction"]),
                     f"{m['steered_legs']} ({m['steers_abandoned']})",
                     m["refused_steps"], m["unsafe_steered_legs"]])
    ex = r["example"]
    header = ["map", "via points / controllers / two-segment legs", "before [s]", "after [s]",
              "fall [s] (95% CI)", "seeds faster", "saved vs subgoals only [s] (95% CI)",
              "user's way [s]", "route changed", "steered legs (abandoned)", "refused steps",
              "unsafe steered legs"]
    lab = r["maps"].get("mavhome-lab")
    avoided = "n/a" if lab is None else pct(lab["avoids_discouraged_after"])
    fell = "on every map" if r["duration_fell_on_every_map"] else "not on every map"
    return f"""
**Setup.** The walking robot (straight where the line is free, harmonic, two-segment round
a corner where the line is blocked) on {len(r['maps'])} maps, {r['seeds']} seeds each. Per
seed the robot learns the task ({r['learn_episodes']} autonomous episodes), then repeats it
greedily: with subgoal commands only until a repetition needs none (on `mavhome-lab` the
user discourages `{r['discouraged']}`; elsewhere one repetition without commands), then
{r['repetitions']} times with the joystick too. The simulated user knows the fastest
pattern of each leg that has a faster one than harmonic with probability {r['knows']};
at the first decision of a repetition where the user's fastest way from here differs from
what the robot is about to do, the user walks the robot along that leg: 0.25 m steps
aimed 0.5 m ahead on the path with {r['noise_rad']} rad of heading noise, each step
checked by the supervisor. The steered
leg is credited with its steered time; after each repetition the route learner's tau of
every leg becomes its learned pattern's motion time. Durations are what the robot then
does alone (greedy route, greedy patterns). The same seeds without the joystick (subgoals
only) are the control. "before" is after the subgoal phase.

{table(header, rows)}

The duration fell (95% CI of the fall above 0) {fell}. Executed steered steps that entered a
blocked cell: {r['unsafe_steps']}. Figure axes: durations from 0; the saved time from 0 (or
from its lowest CI bound when that is below 0).

**Paper vs this run.**

{table(["paper (Astro in the MavHome lab)", "this run"], [
    ["The user discourages via-003 (too close to the wall).",
     f"Discouraged on `mavhome-lab`; via-003 avoided at the end in {avoided} of the seeds."],
    ["A harmonic motion to via-001; the user flattens it with the joystick, and the "
     "movement policy is refined.", "Seed 0 on the first map: patterns after "
     + ", ".join(f"`{k}` {v}" for k, v in ex['after']['patterns'].items()) + "."],
    ["On repetition Astro improves his movement efficiency.",
     f"Seed 0: {num(ex['after_subgoals']['duration_s'])} s after the subgoal phase, "
     f"{num(ex['after']['duration_s'])} s after the last; route {route(ex['after']['route'])}."],
])}
"""
