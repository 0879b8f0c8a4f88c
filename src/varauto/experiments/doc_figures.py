"""The figures of docs/experiments.md and the README, written from a committed results.json.

A doc marks each part that holds measured figures:

    <!-- results: NAME -->
    ...text written by BLOCKS[NAME](results)...
    <!-- /results -->

:func:`fill` rewrites every marked part from a ``results.json`` (what ``varauto reproduce``
writes), and :func:`stale` says which parts differ from it. ``varauto reproduce
--report-only`` runs nothing: it rewrites the marked parts of the docs from
``docs/results/results.json``, and a test fails when a doc's figures are not that file's
(``tests/experiments/test_doc_figures.py``). So a figure in the docs is either in a marked
part, generated, or it is not a measured figure.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from varauto.experiments import command_cost
from varauto.experiments.report_text import interval, num, pct, table
from varauto.outputs import write_output

RESULTS = Path("docs/results/results.json")
"""The committed results the docs are written from (relative to the repository)."""
DOCS = (Path("docs/experiments.md"), Path("README.md"), Path("docs/model.md"),
        Path("docs/learning.md"))
"""The docs with marked parts."""
REPORT_MAPS = ("office", "loop", "mavhome-lab", "building", "ring-3-0", "rooms-3x3-0")
"""The speed-up's own maps (the built-in ones and the two generated at seed 0)."""
_BLOCK = re.compile(r"(<!-- results: ([a-z0-9-]+) -->\n)(.*?)(<!-- /results -->)", re.S)


def _groups(sp: dict[str, Any]) -> dict[str, list[str]]:
    """The speed-up's maps by kind: the report's own, the held-out ones, the user's files."""
    held = set(sp.get("held_out", []))
    names = list(sp["maps"])
    return {"report": [n for n in names if n in REPORT_MAPS],
            "held-out": [n for n in names if n in held],
            "real": [n for n in names if n not in held and n not in REPORT_MAPS]}


def command(r: dict[str, Any]) -> str:
    """The command that wrote the results (map files by name: paths are the machine's)."""
    which = "all" if len(r["experiments"]) > 1 else r["experiments"][0]
    maps = "".join(f" --map {Path(m).parent.name}/{Path(m).name}" for m in r.get("maps", ()))
    held = " --held-out" if r.get("held_out") else ""
    return (f"`varauto reproduce {which} --seeds {r['seeds']}{held}{maps} --out DIR` at the "
            "library's defaults")


def speedup_oracle(r: dict[str, Any]) -> str:
    """Per map, with the 10% oracle: our method, the best peer, the best autonomous learner,
    on the primary measure and the run time; and the same from a zero start."""
    sp = r["speedup"]
    kinds = {n: k for k, names in _groups(sp).items() for n in names}
    rows = []
    for name, m in sp["maps"].items():
        h, z, o = m["headline"], m["headline"]["zero_start"], m["table"]["oracle"]
        rows.append([
            f"`{name}`", kinds[name], interval(h["full_mean"], h["full_ci95"]),
            f"{interval(h['best_peer_mean'], h['best_peer_ci95'])} (`{h['best_peer_label']}`)",
            "yes" if h["full_within_best_peer"] else "**no**",
            f"{num(h['full_time_s'], 0)} / {num(h['best_peer_time_s'], 0)}",
            f"{interval(h['ratio_autonomous_over_full'], h['ratio_ci95'], 2)}x",
            f"{interval(z['full_mean'], z['full_ci95'])} / "
            f"{interval(z['best_peer_mean'], z['best_peer_ci95'])} (`{z['best_peer_label']}`)",
            "yes" if z["full_within_best_peer"] else "**no**",
            f"{o['full']['never_stays']} / {o[h['best_peer']]['never_stays']}",
        ])
    header = ["map", "kind", "ours: episodes to stay optimal", "best peer", "ours within its CI",
              "run time (s), ours / peer", "best autonomous / ours",
              "zero start: ours / best peer", "within", "seeds never staying, ours / peer"]
    return table(header, rows)


def speedup_verdict(r: dict[str, Any]) -> str:
    """How many maps of each kind our method is within the best peer's interval on."""
    sp = r["speedup"]
    parts = []
    for kind, names in _groups(sp).items():
        if not names:
            continue
        heads = [sp["maps"][n]["headline"] for n in names]
        within = [n for n, h in zip(names, heads, strict=True) if h["full_within_best_peer"]]
        zero = sum(h["zero_start"]["full_within_best_peer"] for h in heads)
        missed = [f"`{n}`" for n in names if n not in within]
        parts.append(f"* {kind} maps: within the best peer's 95% interval, or better, on "
                     f"**{len(within)} of {len(names)}**"
                     + (f" (not on {', '.join(missed)})" if missed else "")
                     + f"; from a zero start {zero} of {len(names)}.")
    return "\n".join(parts)


def speedup_autonomous(r: dict[str, Any]) -> str:
    """On how many maps our method stays optimal sooner than the best tuned autonomous
    learner, and where not."""
    maps = r["speedup"]["maps"]
    ratios = {n: m["headline"]["ratio_autonomous_over_full"] for n, m in maps.items()}
    faster = [n for n, x in ratios.items() if x > 1]
    slower = [f"`{n}` {num(x, 2)}x" for n, x in ratios.items() if x <= 1]
    return (f"sooner than the best tuned autonomous learner on {len(faster)} of {len(maps)} "
            f"maps (it needs up to {num(max(ratios.values()), 2)}x as many episodes)"
            + (f", not on {', '.join(slower)}" if slower else ""))


def speedup_users(r: dict[str, Any]) -> str:
    """Under the random, adversary and loop users: seeds with a greedy loop and final
    success, per method, summed over every map of the run."""
    sp = r["speedup"]
    methods = ("full", "training", "shaping", "advise", "unbounded")
    rows = []
    for user in ("random", "adversary", "loop"):
        cells = []
        for family in methods:
            runs = [m["table"][user][family] for m in sp["maps"].values()]
            looped = sum(s["seeds_with_a_loop"] for s in runs)
            success = sum(s["final_success"] for s in runs) / len(runs)
            cells.append(f"{looped} looped; {pct(success)} succeed")
        rows.append([f"`{user}`", *cells])
    return (f"Over the {len(sp['maps'])} maps x {sp['seeds']} seeds of the run (seeds with a "
            "greedy loop once the greedy route reached the goal; mean final success):\n\n"
            + table(["user", *[f"`{f}`" for f in methods]], rows))


def guide_study(r: dict[str, Any]) -> str:
    """Guided exploration off and on, from a zero and the optimistic start, per map."""
    maps = r["speedup"]["maps"]
    labels = [row["label"] for row in next(iter(maps.values()))["guide_study"]]
    rows = [[f"`{name}`", *[interval(row["mean"], row["ci95"]) for row in m["guide_study"]]]
            for name, m in maps.items()]
    return table(["map", *[f"`{label}`" for label in labels]], rows)


def loop_freedom(r: dict[str, Any]) -> str:
    lf = r["loop_freedom"]
    return (f"{lf['default_greedy_loop_boundaries']:,} of {lf['default_boundaries']:,} episode "
            f"boundaries with a greedy loop at the defaults, "
            f"{lf['unbounded_greedy_loop_boundaries']:,} without the bounds "
            f"({len(lf['maps'])} maps x loop, random and adversary users x {lf['seeds']} seeds, "
            f"{lf['episodes_with_user']} episodes with the user and {lf['episodes_after']} "
            "after)")


def subgoals(r: dict[str, Any]) -> str:
    rows = [row for row in r["subgoal_sensitivity"]["rows"] if "(default)" in row["variant"]]
    kept, trials = sum(x["kept"] for x in rows), sum(x["trials"] for x in rows)
    per = ", ".join(f"`{x['map']}` {x['kept']}/{x['trials']}" for x in rows)
    return (f"one subgoal command kept in **{kept} of {trials}** trials at the default "
            f"`{rows[0]['variant']}` ({per}; {r['subgoal_sensitivity']['seeds']} seeds, "
            "kept = passed by the greedy route 100 episodes later)")


def task_modification(r: dict[str, Any]) -> str:
    tm = r["task_modification"]
    k = tm["over_seeds"]["kappa"]
    return (f"`subgoal:{tm['subgoal']}` on `{tm['map']}` (f `{tm['f']}`, kappa {tm['kappa']:g}): "
            f"route before {' -> '.join(tm['route_before'])} ({num(tm['duration_before_s'])} s), "
            f"after {' -> '.join(tm['route_after'])} ({num(tm['duration_after_s'])} s), passes "
            f"the subgoal: {tm['passes_subgoal']}; over {k['seeds']} seeds it passes in "
            f"{pct(k['passes_subgoal'])}, reaches the goal in {pct(k['reached_goal'])}, "
            f"loop-free in {pct(k['loop_free'])}")


def loop_filtering(r: dict[str, Any]) -> str:
    lf = r["loop_filtering"]
    over = lf["over_seeds"]
    return (f"{lf['loop_steps_executed']} of {lf['commands']} loop commands executed, "
            f"{lf['commands_at_bound']} clipped at the upper bound; over {over['seeds']} seeds "
            f"loop-free at the end {pct(over['loop_free_bounded'])} (without the bounds "
            f"{pct(over['loop_free_unbounded'])}), the order of the actions at "
            f"`{lf['loop'][0]}` re-established in {pct(over['order_restored']['bounded'])} and "
            f"its best action in {pct(over['best_action_restored']['bounded'])} (without the "
            f"bounds {pct(over['order_restored']['unbounded'])} and "
            f"{pct(over['best_action_restored']['unbounded'])})")


def joystick(r: dict[str, Any]) -> str:
    jt = r["joystick_teaching"]
    rows = [[f"`{m}`" + (" (tuned baseline)" if m == jt["baseline"] else ""),
             interval(s["stay_mean"], s["stay_ci95"]), interval(s["first_mean"], s["first_ci95"]),
             f"{s['never_stays']} of {jt['seeds']}"] for m, s in jt["methods"].items()]
    ratios = "; ".join(f"`{m}` {interval(v[0], v[1:], 2)}x" for m, v in jt["ratios"].items())
    return (table(["method", "episodes to stay optimal", "episodes to first optimal",
                   "never stays optimal"], rows)
            + f"\n\nTuned autonomous over each joystick method: {ratios}. Executed steps "
            f"entering a blocked cell: {jt['collisions']} of "
            f"{jt['moved_steps'] + jt['slid_steps'] + jt['stopped_steps']:,} stick samples.")


def multi_level(r: dict[str, Any]) -> str:
    ml = r["multi_level"]
    rows = [[f"`{n}`", num(m["before_s"]), num(m["after_s"]), interval(m["fall_s"], m["fall_ci95"]),
             pct(m["fell_fraction"]), interval(m["gain_over_subgoals_only_s"], m["gain_ci95"]),
             str(m["unsafe_steered_legs"])] for n, m in ml["maps"].items()]
    return table(["map", "duration before (s)", "after (s)", "fall (s)", "seeds faster",
                  "gain over subgoals only (s)", "unsafe steered legs"], rows)


def robustness(r: dict[str, Any]) -> str:
    rows = [[f"`{k}`", f"`{c['user']}`", ", ".join(f"{a}={b!r}" for a, b in
                                                   c["settings"].items()) or "defaults",
             pct(c["never_a_loop"]), pct(c["loop_free_at_end"]), pct(c["optimal_at_end"]),
             pct(c["goal_always_reached_after"])]
            for k, c in r["robustness"]["cases"].items()]
    return table(["case", "user", "settings", "seeds never looping", "loop-free at the end",
                  "optimal at the end", "goal reached in every episode after"], rows)


def _users_line(sp: dict[str, Any], family: str, user: str) -> tuple[int, float]:
    """Seeds with a greedy loop and mean final success of a method under a user, all maps."""
    runs = [m["table"][user][family] for m in sp["maps"].values()]
    return (sum(s["seeds_with_a_loop"] for s in runs),
            sum(s["final_success"] for s in runs) / len(runs))


def cost_price_verdict(r: dict[str, Any]) -> str:
    """How the default budget's learning speed compares with the paper's bounds (oracle)."""
    price = r["command_cost"]["price"]
    default, paper = (f"{label}, q_init 1" for label in command_cost.PRICE_VARIANTS)
    slower = [n for n, c in price.items()
              if c[default]["stays_optimal"] > c[paper]["stays_optimal"]]
    worst = max(price, key=lambda n: price[n][default]["stays_optimal"]
                / price[n][paper]["stays_optimal"])
    w = price[worst]
    return (f"From the optimistic start the budget settles later than the paper's bounds on "
            f"{len(slower)} of {len(price)} maps (`{worst}` most: "
            f"{num(w[default]['stays_optimal'])} episodes against "
            f"{num(w[paper]['stays_optimal'])})")


def readme_headline(r: dict[str, Any]) -> str:
    """The README's promises, as the results say them."""
    sp, groups = r["speedup"], _groups(r["speedup"])
    heads = [m["headline"] for m in sp["maps"].values()]
    within = sum(h["full_within_best_peer"] for h in heads)
    ratios = [h["ratio_autonomous_over_full"] for h in heads]
    peers = [h["best_peer"] for h in heads]
    peer = max(sorted(set(peers)), key=peers.count)
    kinds = ", ".join(f"{len(v)} {k}" for k, v in groups.items() if v)
    users = ("random", "adversary", "loop")
    looped = sum(_users_line(sp, "full", u)[0] for u in users)
    success = sum(_users_line(sp, "full", u)[1] for u in users) / len(users)
    _, advise = _users_line(sp, "advise", "adversary")
    return (f"* **loop-free:** {loop_freedom(r)};\n"
            f"* **subgoals stick:** {subgoals(r)};\n"
            f"* **learning speed:** with a user who gives the optimal action at 10% of the "
            f"decisions, the best tuned autonomous learner needs {num(min(ratios), 2)}x to "
            f"{num(max(ratios), 2)}x as many episodes as the default learner until its greedy "
            f"route is optimal for good; the default learner is within the best tuned peer's "
            f"95% interval, or better, on **{within} of {len(heads)}** maps ({kinds}; "
            f"{sp['seeds']} seeds), and the best peer is `{peer}` on {peers.count(peer)} of "
            "them;\n"
            f"* **unreliable users:** under random, adversarial and loop-commanding users the "
            f"default learner's greedy policy looped in {looped} of "
            f"{len(users) * len(heads) * sp['seeds']:,} runs and reached the goal at the end "
            f"in {pct(success)} of them; tuned Advise ended at the goal in {pct(advise)} of "
            "the runs under the adversary ([docs/experiments.md](docs/experiments.md), "
            "\"Results\").")


BLOCKS: dict[str, Callable[[dict[str, Any]], str]] = {
    "command": command, "speedup-oracle": speedup_oracle, "speedup-verdict": speedup_verdict,
    "speedup-users": speedup_users, "speedup-autonomous": speedup_autonomous,
    "guide-study": guide_study,
    "loop-freedom": loop_freedom, "subgoals": subgoals,
    "task-modification": task_modification, "loop-filtering": loop_filtering,
    "joystick": joystick, "multi-level": multi_level, "robustness": robustness,
    "readme-headline": readme_headline,
    "command-cost-keep": lambda r: command_cost.keep_table(r["command_cost"]),
    "command-cost-builtin": lambda r: command_cost.builtin_table(r["command_cost"]),
    "command-cost-price": lambda r: command_cost.price_table(r["command_cost"]),
    "command-cost-price-verdict": cost_price_verdict,
}
"""Every marked part's writer, by the name in its marker."""


def fill(text: str, results: dict[str, Any], where: str = "doc") -> str:
    """``text`` with every marked part rewritten from ``results``.

    Raises:
        ValueError: a marker names no writer of :data:`BLOCKS` (naming ``where``).
    """
    def write(match: re.Match[str]) -> str:
        name = match.group(2)
        if name not in BLOCKS:
            raise ValueError(f"{where}: <!-- results: {name} -->: no such part "
                             f"(known: {', '.join(BLOCKS)})")
        return f"{match.group(1)}{BLOCKS[name](results).strip()}\n{match.group(4)}"

    return _BLOCK.sub(write, text)


def stale(path: Path, results: dict[str, Any]) -> list[str]:
    """The names of ``path``'s marked parts whose text is not what ``results`` gives."""
    text = Path(path).read_text(encoding="utf-8")
    fresh = {m.group(2): m.group(3) for m in _BLOCK.finditer(fill(text, results, str(path)))}
    return [m.group(2) for m in _BLOCK.finditer(text) if fresh[m.group(2)] != m.group(3)]


def write_docs(paths: tuple[Path, ...], results: dict[str, Any]) -> list[Path]:
    """Rewrite the marked parts of ``paths`` (each file whole, atomically); the ones changed."""
    changed = []
    for path in paths:
        text = Path(path).read_text(encoding="utf-8")
        new = fill(text, results, str(path))
        if new != text:
            write_output(Path(path), new.encode("utf-8"))
            changed.append(Path(path))
    return changed
