"""The prose of report.md's figure sections: setup, numbers, and the paper beside this run.

Every number comes from the experiment's results (the same dict that goes to results.json),
so the text can never disagree with the data. :mod:`~varauto.experiments.report_stats`
writes the sections of the experiments over seeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def route(names: Sequence[str]) -> str:
    """``a -> b -> c`` in code style."""
    return "`" + " -> ".join(names) + "`"


def num(x: Any, digits: int = 1) -> str:
    """A number for prose (``n/a`` for ``None``)."""
    return "n/a" if x is None else f"{float(x):.{digits}f}"


def interval(mean: Any, ci: Sequence[Any], digits: int = 1) -> str:
    """A mean with its interval for prose and tables: ``12.3 [10.1, 14.8]``."""
    return f"{num(mean, digits)} [{num(ci[0], digits)}, {num(ci[1], digits)}]"


def pct(x: Any) -> str:
    """A fraction as a percentage."""
    return "n/a" if x is None else f"{100.0 * float(x):.0f}%"


def table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def task_modification_text(r: dict[str, Any], settings: Any) -> str:
    """Section of the task-modification experiment (Figs. 3, 4)."""
    prev, new = r["values"]["previous_best"], r["values"]["new_best"]
    seeds, weak = r["over_seeds"]["kappa"], r["over_seeds"]["default_kappa"]
    state = f"`{r['changed_state']}`"
    return f"""
**Setup.** Map `{r['map']}`, wheeled robot. The robot learns the task for
{r['learn_episodes']} autonomous episodes from random via points; then, in one episode
from the start, the user gives a single subgoal command `go via {r['subgoal']}` at the
first decision (the supervisor's shortest safe route there is followed, each step a user
command), the robot resumes from `{r['subgoal']}`, and {r['after_episodes']} more
autonomous episodes follow. Settings: the shared ones (f = {r['f']}, kappa
{num(r['kappa'], 1)}). With the bounds, a commanded action can at most reach the value of
the via point it leads to, so the policy changes through the penalty the same command puts
on the other actions of each commanded state (the lower bound lets it take almost all of
their worth). With the first version's f ({r['default_kappa']['f']}, kappa
{num(r['default_kappa']['kappa'], 0)}), the same run ends on
{route(r['default_kappa']['route_after'])} (passes the subgoal:
{r['default_kappa']['passes_subgoal']}).

{table(["", "this run (seed 0)"], [
    ["route before", route(r["route_before"]) + f" ({num(r['duration_before_s'])} s)"],
    ["executed with the command", route(r["commanded_route"])],
    ["route after", route(r["route_after"]) + f" ({num(r['duration_after_s'])} s)"],
    ["passes the subgoal / reaches the goal / loop-free",
     f"{r['passes_subgoal']} / {r['reached_goal']} / {r['loop_free_after']}"],
    ["later episodes whose greedy route passes the subgoal",
     pct(r["after_episodes_passing_subgoal"])],
    [f"seeds passing the subgoal at the end, f = {seeds['f']}, kappa {num(seeds['kappa'], 1)}",
     f"{pct(seeds['passes_subgoal'])} of {seeds['seeds']}"],
    [f"the same with f = {weak['f']}, kappa {num(weak['kappa'], 0)}",
     f"{pct(weak['passes_subgoal'])} of {weak['seeds']}"],
])}

**Paper vs this run.**

{table(["figure", "paper", "this run"], [
    ["Fig. 3", "Policy arrows before (left) and after (right) one command to go behind "
     "the cubicle in the bottom-left room; afterwards the policy passes there.",
     f"Same picture: before, {route(r['route_before'])}; after one command, "
     f"{route(r['route_after'])}. The detour costs "
     f"{num(r['duration_after_s'] - r['duration_before_s'])} s per run, the price of the "
     "user's preference."],
    ["Fig. 4", "Q-value (top) and user reward (bottom) of the previously best action "
     "(black) and the new best (grey): the command raises the user reward, the Q order swaps.",
     f"At {state}: Q of `{r['previous_best']}` {num(prev['q_before_command'])} before the "
     f"command, {num(prev['q_end'])} at the end; Q of `{r['new_best']}` "
     f"{num(new['q_before_command'])} -> {num(new['q_end'])}. r_u of the new best is "
     f"f(bias) = {num(new['r_u_raw_end'])}, clipped at each update to the upper bound "
     f"(last: {num(new['r_u_last_update'])} under {num(new['upper_bound_last_update'])}); "
     f"the previously best carries f(bias) = {num(prev['r_u_raw_end'])}, applied whenever "
     f"it runs ({prev['updates_after_command']} update(s) after the command)."],
])}

**Where they differ.** The paper shows the effect with its own (unstated) reward scale;
here the share f scales it to the values, and before the command the bound is only as wide as the
values learned so far (docs/model.md §4: at Q = 0 the user cannot add reward; the dashed
bound in Fig. 4 opens as the task is learned). The change rests on the penalties of the
other actions more than on the commanded action's reward, which the bounds cap.
"""


def _spread(values: Sequence[int | None]) -> str:
    """``min-max (median m)`` of the values that are not ``None``, and how many are."""
    known = sorted(v for v in values if v is not None)
    if not known:
        return "n/a"
    missing = len(values) - len(known)
    text = f"{known[0]}-{known[-1]} (median {known[len(known) // 2]})"
    return text + (f", {missing} never" if missing else "")


def loop_filtering_text(r: dict[str, Any]) -> str:
    """Section of the loop-filtering experiment (Figs. 6, 7)."""
    a, b = r["loop"]
    over = r["over_seeds"]
    spread = _spread(over["episodes_until_loop_free"])
    spread_normalised = _spread(over["episodes_until_loop_free_normalised"])
    if all(u == 0 for u in over["episodes_until_loop_free_normalised"]):
        after_normalised = "leave no greedy loop in any episode after them"
    else:
        after_normalised = f"leave a loop for {spread_normalised} episodes"
    return f"""
**Setup.** Map `{r['map']}`, wheeled robot, the shared settings. The robot learns the task
for {r['learn_episodes']} autonomous episodes; then the user commands the loop `{a}` <->
`{b}` {r['commands']} times (`loop:{a},{b}:{r['commands']}`: a subgoal `{a}` when the robot
is elsewhere, then "go to {b}" at `{a}` and "go to {a}" at `{b}`); then
{r['after_episodes']} autonomous episodes. The same run with `LearnSettings(bounds=False)`
is the ablation.

{table(["", "bounded r_u", "unbounded (ablation)"], [
    ["route before", route(r["route_before"]), route(r["route_before"])],
    ["loop steps executed while commanded",
     f"{r['loop_steps_executed']} of {r['commands']}", "same commands"],
    ["commanded loop updates whose f(bias) reached the upper bound",
     f"{r['commands_at_bound']} of {r['loop_steps_executed']}", "no bound"],
    ["route after", route(r["route_after"]), route(r["route_after_unbounded"])],
    ["loop-free from every via point at the end",
     r["loop_free_after"], r["loop_free_after_unbounded"]],
    ["action order at `" + a + "` before / after",
     f"{', '.join(r['order_before'])} / {', '.join(r['order_after'])}", ""],
    ["autonomous episodes after the commands with a greedy loop",
     f"{r['episodes_with_a_loop_after']} of {r['after_episodes']} "
     f"(loop-free for good after {r['episodes_until_loop_free']})", ""],
    [f"seeds loop-free at the end (of {over['seeds']})",
     pct(over["loop_free_bounded"]), pct(over["loop_free_unbounded"])],
    ["episodes until loop-free for good, over seeds", spread, "never"],
    ["the same with the normalised f", spread_normalised, ""],
    [f"seeds whose action order at `{a}` is the one before the commands (of {over['seeds']})",
     pct(over["order_restored"]["bounded"]), pct(over["order_restored"]["unbounded"])],
    [f"seeds whose best action at `{a}` is the one before the commands",
     pct(over["best_action_restored"]["bounded"]),
     pct(over["best_action_restored"]["unbounded"])],
])}

**Paper vs this run.**

{table(["figure", "paper", "this run"], [
    ["Fig. 6", "The loop the user specified (left) and the loop-free policy the robot "
     "executes after learning (right).",
     f"Left: the commanded loop; middle: the policy at the end, {route(r['route_after'])}, "
     f"loop-free: {r['loop_free_after']}; right (not in the paper): the unbounded ablation "
     f"keeps the loop, {route(r['route_after_unbounded'])}."],
    ["Fig. 7", "The user reward rises until it reaches the bounds; once they are enforced "
     "the Q-values re-establish the original order and the initially best action is chosen "
     "again, as soon as no further commands are received.",
     f"The user reward of `{a} -> {b}` is clipped at the upper bound in "
     f"{r['commands_at_bound']} of {r['loop_steps_executed']} commanded updates and the "
     f"original best, `{r['order_before'][0]}`, is best again at the end; over "
     f"{over['seeds']} seeds the whole order at `{a}` is re-established in "
     f"{pct(over['order_restored']['bounded'])} and the best action in "
     f"{pct(over['best_action_restored']['bounded'])} (without the bounds: "
     f"{pct(over['order_restored']['unbounded'])} and "
     f"{pct(over['best_action_restored']['unbounded'])}); autonomous "
     f"episodes after the commands with a greedy loop: {r['episodes_with_a_loop_after']}."],
])}

**Where they differ, and why.** The bounds are applied with the current estimates, and the
paper's argument (values strictly increase along a greedy route) holds at a fixed point.
The loop commands also put a negative bias on `{a}`'s other actions, so a penalty can lower
V({a}) at once while the loop's values, raised against the old V({a}), stay above it: in
the first version that left a greedy loop for dozens of episodes after the commands. The
learner now restores the order invariant `Q(p,s) <= (1 - margin) V(s)` after every update
(docs/model.md §4.3), so the greedy policy has no loop at any moment: here
{r['episodes_with_a_loop_after']} of {r['after_episodes']} episodes after the commands had
one, and over {over['seeds']} seeds the policy was loop-free for good after {spread}
episodes. Without the bounds nothing pulls the loop's values back: the ablation loops
forever. With the normalised f (`kappa * b / ((n - 1) N(s))`) the same commands
{after_normalised} ({pct(over['loop_free_normalised'])} of the seeds loop-free at the end).
"""
