"""The prose of report.md's sections over seeds: the speed-up and the robustness experiments."""

from __future__ import annotations

from typing import Any

from varauto.experiments.report_text import num, pct, table


def _method_rows(methods: dict[str, Any], seeds: int) -> list[list[Any]]:
    return [[f"`{m}`", f"{num(s['mean'])} [{num(s['ci95'][0])}, {num(s['ci95'][1])}]",
             num(s["median"]), f"{s['never_optimal']} of {seeds}", pct(s["optimal_at_end"]),
             num(s["commands_per_run"], 0)] for m, s in methods.items()]


def speedup_text(r: dict[str, Any], descriptions: dict[str, str]) -> str:
    """Section of the speed-up experiment."""
    seeds, m = r["seeds"], r["methods"]
    header = ["method", "episodes to optimal, mean [95% CI]", "median", "never optimal",
              "optimal at the end", "commands per run"]
    variants = []
    for label, v in r["variants"].items():
        ratio = v["ratio_autonomous_over_full"]
        change = ", ".join(f"{k} = {x!r}" for k, x in v["settings"].items())
        variants.append(f"**Variant `{label}`** ({change}): "
                        f"autonomous / full = {num(ratio['ratio'], 2)}x "
                        f"[{num(ratio['ci95'][0], 2)}, {num(ratio['ci95'][1], 2)}].\n\n"
                        + table(header, _method_rows(v["methods"], seeds)))
    best_peer = min(("shaping", "advise"), key=lambda k: m[k]["mean"])
    return f"""
**Setup.** Map `{r['map']}` ({r['via_points']} via points, {r['controllers']} admissible
controllers, several routes within a few seconds of each other: the most interesting
learning problem of the built-in maps), from the task's start,
{r['episodes']} episodes per run, {seeds} seeds per method. After every episode the
greedy route from the start is compared with `shortest_route` by run time
({num(r['optimal_duration_s'])} s); "episodes to optimal" is the first episode where they
are equal (a run that never gets there counts as {r['episodes'] + 1}, so such a mean is a
lower bound). Every method but the autonomous one is fed the same simulated user,
`{r['user']}`: an optimal action at 10% of the decisions, with the same seed for the same
run. Settings: the shared ones with **f normalised** (`kappa * b / ((n - 1) N(s))`): with
the linear f an oracle that answers hundreds of times makes the user reward of the
transitions into the goal, which have no upper bound, grow without limit and outweigh the
task (see the `linear_f` variant). Only `full` and `unbounded` use f at all. Intervals are
percentile bootstraps of the mean (2000 resamples).

Methods: {'; '.join(f'`{k}`: {v}' for k, v in descriptions.items())}. The baselines'
definitions are in `docs/experiments.md`.

{table(header, _method_rows(m, seeds))}

**Headline: autonomous / full = {num(r['ratio_autonomous_over_full'], 2)}x**
(95% bootstrap CI {num(r['ratio_ci95'][0], 2)}-{num(r['ratio_ci95'][1], 2)}; mean episodes
to optimal, autonomous over our method). {m['autonomous']['never_optimal']} of {seeds}
autonomous runs never found the optimal route within {r['episodes']} episodes, so the
autonomous mean and the ratio are lower bounds.

{chr(10).join(v + chr(10) for v in variants)}
**Paper vs this run.** The paper states that training input "can dramatically improve the
speed of policy acquisition" (citing Clouse & Utgoff 1992) but reports no measurement; the
numbers above are this project's own. What they show: commands as guidance alone help in
the typical run (median {num(m['guidance']['median'])} against
{num(m['autonomous']['median'])}) but not reliably ({m['guidance']['never_optimal']} runs
never optimal: what is only shown is not learned); as training samples they do most of
the work (`training`
{num(m['training']['mean'])} vs `full` {num(m['full']['mean'])}); the bounded user reward
adds little when Q starts at zero, because the upper bound is closed until values are
learned (MODEL.md §4). Both peer methods, fed the same commands, reach the optimal route
sooner on average than ours (`{best_peer}`: {num(m[best_peer]['mean'])}); their advice acts
from the first command, while ours waits for the bound to open. With an optimistic start
(`optimistic_q`) the autonomous learner explores systematically and the ratio shrinks to
{num(r['variants']['optimistic_q']['ratio_autonomous_over_full']['ratio'], 2)}x.
"""


def robustness_text(r: dict[str, Any]) -> str:
    """Section of the robustness experiment."""
    c = r["cases"]
    rows = [[f"`{k}`", f"`{v['user']}`", ", ".join(f"{a}={b!r}" for a, b in
                                                    v["settings"].items()) or "shared",
             pct(v["optimal_at_end"]), pct(v["episodes_optimal"]), pct(v["never_a_loop"]),
             pct(v["loop_free_at_end"]), pct(v["episodes_reaching_goal_with_user"]),
             pct(v["goal_always_reached_after"])] for k, v in c.items()]
    header = ["case", "user", "settings", "seeds optimal at the end of the user's episodes",
              "episodes with an optimal greedy route", "seeds with no loop at any time",
              "seeds loop-free at the end", "episodes reaching the goal with the user",
              "seeds reaching the goal in every episode after"]
    lin, nor = c["adversary_bounded"], c["adversary_normalised"]
    return f"""
**Setup.** Map `{r['map']}`, {r['seeds']} seeds. Every seed starts from the learned task
(the learner's own update swept to its fixed point: the optimal, loop-free policy), then
the user answers at P = {r['p']} of the decisions for {r['episodes']} episodes while
learning goes on, then the robot runs {r['after_episodes']} episodes alone. "Loop" means
that from some via point the greedy policy never reaches the goal, checked after every
episode. `random:P` commands a uniformly random admissible action; `adversary:P` the action
leading away from the goal.

{table(header, rows)}

**Paper vs this run.** The paper: "a user could specify a different, random action every
time the robot enters a particular situation. Under these circumstances, the user rewards
... would cancel out", and the bounds ensure no loops "even if explicitly commanded". This
run: with the linear f the random user's rewards do *not* cancel (the bias is a random walk
that grows like the square root of the commands), and the policy is optimal at the end in
{pct(c['random_linear']['optimal_at_end'])} of the seeds; with the normalised f they fade
as commands accumulate and the policy stays optimal in
{pct(c['random_normalised']['optimal_at_end'])}. Against the adversary the bounds keep the
goal reached once the user stops ({pct(lin['goal_always_reached_after'])} of the seeds
with the linear f, {pct(nor['goal_always_reached_after'])} with the normalised f) and the
policy settles loop-free ({pct(lin['loop_free_at_end'])} / {pct(nor['loop_free_at_end'])}),
but with the linear f **{pct(1 - lin['never_a_loop'])} of the seeds pass through a
transient greedy loop** while the adversary is active: the same stale-value effect as in
the loop-filtering experiment (a penalty lowers a state's value at once; values raised
under the old one then exceed it until they are unlearned). With the normalised f the
adversary's influence is small and no seed ever loops
({pct(nor['never_a_loop'])}); without the bounds every seed ends in a loop
({pct(c['adversary_unbounded']['loop_free_at_end'])} loop-free at the end).
"""
