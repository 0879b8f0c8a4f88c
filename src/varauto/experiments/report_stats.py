"""The prose of report.md's sections over seeds: the speed-up and the robustness experiments."""

from __future__ import annotations

from typing import Any

import numpy as np

from varauto.experiments.common import wilson
from varauto.experiments.report_text import interval, num, pct, table


def _cell(s: dict[str, Any]) -> str:
    """One method under one user: episodes to stay optimal, loop episodes, final success."""
    slo, shi = s["final_success_ci95"]
    return (f"{interval(s['mean'], s['ci95'])}; loops {num(s['loop_episodes_mean'])} "
            f"({s['seeds_with_a_loop']} seeds); success {pct(s['final_success'])} "
            f"[{pct(slo)}, {pct(shi)}]")


def _measures(s: dict[str, Any]) -> list[str]:
    """The three measures of learning speed of one configuration (oracle)."""
    return [interval(s["mean"], s["ci95"]), interval(s["time_mean"], s["time_ci95"], 0),
            interval(s["first_mean"], s["first_ci95"])]


def _map_section(name: str, m: dict[str, Any], seeds: int, cap: int) -> str:
    users = list(m["users"])
    rows = [[f"`{m['best'][f]['label']}`", *[_cell(m["table"][u][f]) for u in users]]
            for f in m["best"]]
    speed = [[f"`{m['best'][f]['label']}`", *_measures(m["table"]["oracle"][f])]
             for f in m["best"]]
    grid = [[f"`{row['label']}`", *_measures(row)]
            for rows_ in m["grid"].values() for row in rows_]
    study = [[f"`{row['label']}`", *_measures(row)] for row in m["guide_study"]]
    measures = ["episodes to stay optimal", "total run time (s)", "episodes to first optimal"]
    h, z = m["headline"], m["headline"]["zero_start"]

    def verdict(within: bool) -> str:
        return ("no more than the best peer's upper bound" if within else
                "more than the best peer's upper bound")

    return f"""### Map `{name}`

{m['via_points']} via points, {m['controllers']} controllers, `{m['start']}` ->
`{m['goal']}` (fastest route {num(m['optimal_duration_s'])} s). Users:
{', '.join(f'`{u}` = `{spec}`' for u, spec in m['users'].items())}.
Cells: episodes until the greedy route is optimal and stays optimal, mean [95% CI] (never
counts as {cap + 1}); mean episode boundaries with a greedy loop once the greedy route has
reached the goal (seeds with any, of {seeds}); final success [95% Wilson CI].

{table(["method (best configuration)", *users], rows)}

The three measures of learning speed under `{m['users']['oracle']}` (mean [95% CI]):

{table(["method (best configuration)", *measures], speed)}

Tuning under the oracle (the best configuration has the fewest episodes to stay optimal):

{table(["configuration", *measures], grid)}

Guided exploration from a zero and an optimistic start, same oracle:

{table(["configuration", *measures], study)}

With the oracle our method at the defaults stays optimal after {interval(h['full_mean'],
h['full_ci95'])} episodes, the best peer `{h['best_peer_label']}` after
{interval(h['best_peer_mean'], h['best_peer_ci95'])}: {verdict(h['full_within_best_peer'])}.
Total run time {num(h['full_time_s'], 0)} s against the best peer's
{interval(h['best_peer_time_s'], h['best_peer_time_ci95'], 0)} s. Best autonomous learner
`{h['autonomous_label']}` / our method = {interval(h['ratio_autonomous_over_full'],
h['ratio_ci95'], 2)}x. **From a zero start** (no hop-count prior): our method
{interval(z['full_mean'], z['full_ci95'])}, the best zero-start peer `{z['best_peer_label']}`
{interval(z['best_peer_mean'], z['best_peer_ci95'])} ({verdict(z['full_within_best_peer'])}),
`{z['autonomous_label']}` / our method = {interval(z['ratio_autonomous_over_full'],
z['ratio_ci95'], 2)}x.
"""


def _verdicts(r: dict[str, Any]) -> list[str]:
    """Sentences computed from the table: who wins where, who loops, who fails."""
    out = []
    for family in ("full", "advise", "shaping", "training"):
        looped = sorted({(name, u) for name, m in r["maps"].items()
                         for u, row in m["table"].items() if row[family]["seeds_with_a_loop"]})
        failed = sorted({(name, u) for name, m in r["maps"].items()
                         for u, row in m["table"].items() if row[family]["final_success"] < 1})
        text = f"`{family}`: greedy loops after first reaching the goal in "
        text += (", ".join(f"{n}/{u}" for n, u in looped) or "no case")
        text += "; final success below 100% in "
        text += (", ".join(f"{n}/{u}" for n, u in failed) or "no case") + "."
        out.append(text)
    return out


def speedup_text(r: dict[str, Any]) -> str:
    """Section of the speed-up experiment: every map's table, then the targets' verdicts."""
    cap = r["episodes"] + r["after"]
    f = r["flags"]
    changed = r["settings"]
    sections = "\n".join(_map_section(n, m, r["seeds"], cap) for n, m in r["maps"].items())
    verdicts = "\n".join(f"* {line}" for line in _verdicts(r))
    outside = [f"`{n}`" for n, m in r["maps"].items() if not m["headline"]["full_within_best_peer"]]
    missed = f" (not on {', '.join(outside)})" if outside else ""
    ratios = "; ".join(
        f"`{n}` {num(m['headline']['ratio_autonomous_over_full'], 2)}x "
        f"[{num(m['headline']['ratio_ci95'][0], 2)}, {num(m['headline']['ratio_ci95'][1], 2)}]"
        for n, m in r["maps"].items())
    return f"""
**Setup.** {r['seeds']} seeds per configuration; each run learns from the task's start for
{r['episodes']} episodes with the user, then {r['after']} without. After every episode the
greedy route from the start (a peer's own greedy rule) is read: optimal (as fast as
`shortest_route`), a loop (it revisits a via point), reaching the goal; among equal values
the greedy action is the first in the learner's random tie order, never the lowest index.
Learning speed is measured three ways: the episodes until the greedy route is optimal and
stays optimal to the end of the run (the primary measure, by which tuning picks), the total
run time of the run's episodes (the area under the learning curve), and the episodes to the
first optimal greedy route (secondary: a tie or a passing value can make it early). Our
method (`full`) runs at the library defaults (`LearnSettings()`: q_init = {changed['q_init']}, f
`{changed['user_reward']}`, kappa = {changed['kappa']}, guide_exploration =
{changed['guide_exploration']}); `full_alt` switches guide_exploration. The autonomous
learner and each peer are tuned over a grid under the oracle in the same run (q_init 0 / 0.25 / 1,
shaping's scale, Advise's C), and their best configuration meets every user. Intervals:
percentile bootstrap of the mean (2000 resamples) and Wilson for proportions. Methods:
{'; '.join(f'`{k}`: {v}' for k, v in r['families'].items())}.

{sections}
**Paper vs this run.** The paper says training input "can dramatically improve the speed of
policy acquisition" (citing Clouse & Utgoff 1992) and reports no measurement. This run,
best autonomous learner over our method with the 10% oracle: {ratios}.

**Targets (issue 13 §3), from the tables above.**

* our default method within the best peer's CI under the oracle, on every map:
  **{f['full_within_best_peer']}**{missed}; from a zero start (no hop-count prior):
  {f['full_within_best_peer_from_zero_start']};
* no greedy loop under the loop and adversary users, every map and seed:
  **{f['full_loop_free_under_loop_and_adversary']}** (every user:
  {f['full_loop_free_under_every_user']});
* final success under the loop and adversary users, every map and seed:
  **{f['full_reaches_goal_under_loop_and_adversary']}**.

{verdicts}
"""


def robustness_text(r: dict[str, Any]) -> str:
    """Section of the robustness experiment."""
    c = r["cases"]

    def seeds(fraction: float) -> str:  # a fraction of the seeds, with its Wilson 95% CI
        lo, hi = wilson(np.array(round(fraction * r["seeds"])), r["seeds"])
        return f"{pct(fraction)} [{pct(float(lo))}, {pct(float(hi))}]"

    rows = [[f"`{k}`", f"`{v['user']}`", ", ".join(f"{a}={b!r}" for a, b in
                                                    v["settings"].items()) or "shared",
             seeds(v["optimal_at_end"]), pct(v["episodes_optimal"]), seeds(v["never_a_loop"]),
             seeds(v["loop_free_at_end"]), pct(v["episodes_reaching_goal_with_user"]),
             seeds(v["goal_always_reached_after"])] for k, v in c.items()]
    header = ["case", "user", "settings", "seeds optimal at the end of the user's episodes",
              "episodes with an optimal greedy route", "seeds with no loop at any time",
              "seeds loop-free at the end", "episodes reaching the goal with the user",
              "seeds reaching the goal in every episode after"]
    lin, nor = c["adversary_bounded"], c["adversary_normalised"]
    rl, rn = c["random_linear"], c["random_normalised"]
    if rl["optimal_at_end"] < rn["optimal_at_end"]:
        random_ = (f"with the linear f the rewards do *not* cancel (the bias is a random walk that "
                   f"grows like the square root of the commands): the policy is optimal at the "
                   f"end in {pct(rl['optimal_at_end'])} of the seeds, against "
                   f"{pct(rn['optimal_at_end'])} with the normalised f, whose user reward "
                   "fades as commands accumulate")
    else:
        random_ = (f"the policy is optimal at the end in {pct(rl['optimal_at_end'])} of the "
                   f"seeds with the linear f and {pct(rn['optimal_at_end'])} with the "
                   "normalised f")

    def loops(case: dict[str, Any]) -> str:
        share = 1 - case["never_a_loop"]
        return ("no seed ever has a greedy loop" if share == 0 else
                f"**{pct(share)} of the seeds pass through a greedy loop** at some episode")

    return f"""
**Setup.** Map `{r['map']}`, {r['seeds']} seeds. Every seed starts from the learned task
(the learner's own update swept to its fixed point: the optimal, loop-free policy), then
the user answers at P = {r['p']} of the decisions for {r['episodes']} episodes while
learning goes on, then the robot runs {r['after_episodes']} episodes alone. "Loop" means
that from some via point the greedy policy never reaches the goal, checked after every
episode. `random:P` commands a uniformly random admissible action; `adversary:P` the action
leading away from the goal. Fractions of seeds carry their 95% Wilson interval.

{table(header, rows)}

**Paper vs this run.** The paper: "a user could specify a different, random action every
time the robot enters a particular situation. Under these circumstances, the user rewards
... would cancel out", and the bounds ensure no loops "even if explicitly commanded". This
run, random user at the defaults: {loops(c['random_default'])}; {random_}. Adversary at the
defaults: {loops(c['adversary_default'])}; the goal is reached in every episode after the
user stops in {pct(c['adversary_default']['goal_always_reached_after'])} of the seeds and the
policy is loop-free at the end in {pct(c['adversary_default']['loop_free_at_end'])}. With the
first version's linear f (kappa 5): {loops(lin)}; with the normalised f: {loops(nor)}.
Without the bounds {pct(c['adversary_unbounded']['loop_free_at_end'])} of the seeds are
loop-free at the end.
"""
