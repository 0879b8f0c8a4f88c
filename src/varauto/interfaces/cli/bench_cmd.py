"""``varauto bench``: measured benchmarks (never asserted), each printing a table.

``varauto bench harmonic [--quick] [--json OUT]``: the harmonic controllers (docs/benchmarks.md);
``learn``, ``web`` and ``startup`` likewise.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from varauto.interfaces.cli.common import (
    check_output,
    fail_on_bad_input,
    output_problem,
    write_json,
)
from varauto.maps import load_map

app = typer.Typer(help="Run the benchmarks and print their figures.", no_args_is_help=True)


def met(ok: bool, target: str) -> str:
    """A target column entry: the target and whether this run met it."""
    return f"{target}: {'met' if ok else 'missed'}"


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms" if seconds < 1.0 else f"{seconds:.2f} s"


def harmonic_rows(report: dict[str, Any]) -> list[tuple[str, str, str]]:
    """``(measure, figure, target)`` rows of the harmonic report, for the table."""
    rows = []
    for s in report["small"]:
        rows.append(
            (
                f"{s['map']}: {s['via_points']} controllers",
                _ms(s["via_fields_s"]),
                met(s["via_fields_s"] <= 0.01, "<= 10 ms"),
            )
        )
        rows.append(
            (
                f"{s['map']}: {s['goals']} fields, one factorisation vs one per goal",
                f"{_ms(s['one_factorisation_s'])} vs {_ms(s['per_goal_s'])} ({s['speedup']:.0f}x)",
                "",
            )
        )
    large = report["large"]
    rows.append(
        (
            f"{large['map']} {large['shape'][0]}x{large['shape'][1]}: {large['via_points']} fields",
            f"{_ms(large['total_s'])} (factorise {_ms(large['factorise_s'])}, "
            f"{_ms(large['per_extra_via_s'])} per via point)",
            met(large["total_s"] <= 15.0, "<= 15 s"),
        )
    )
    b = report["building"]
    rows.append(
        (
            f"  {b['backend']} vs SuperLU, same run, best of {b['rounds']}",
            f"{_ms(b['seconds'])} vs {_ms(b['superlu_seconds'])} ({b['speedup']:.2f}x)",
            met(b["met"], f">= {b['target_speedup']}x"),
        )
    )
    for c in large["checks"]:
        rows.append(
            (
                f"  goal {tuple(c['goal'])}: descent reaches goal (all cells / sample)",
                f"{c['discrete_reach_fraction']:.2%} / {c['descent_reach_fraction']:.2%}",
                met(c["discrete_reach_fraction"] == c["descent_reach_fraction"] == 1.0, "100%"),
            )
        )
        rows.append(
            (
                "  paper's convention (obstacles 1, goal 0): stuck",
                f"{c['paper_stuck_fraction']:.1%} (flat at 1.0: {c['paper_plateau_fraction']:.1%})",
                "",
            )
        )
    if "serpentine" in report:
        sp = report["serpentine"]
        rows.append(
            (
                f"serpentine {sp['shape'][0]}x{sp['shape'][1]}: smallest field value",
                f"1e{sp['min_log10_value']:.0f} ({sp['below_float64_fraction']:.0%} of cells "
                "below float64)",
                "",
            )
        )
        rows.append(
            (
                "  descent reaches the goal from (all cells)",
                f"{sp['discrete_reach_fraction']:.2%}",
                met(sp["discrete_reach_fraction"] == 1.0, "100%"),
            )
        )
        length = "not planned" if sp["path_m"] is None else f"{sp['path_m']:.0f} m"
        rows.append(
            (
                "  start -> goal planned end to end (fields + controller paths)",
                f"{length} ({_ms(sp['fields_s'])} + {_ms(sp['plan_s'])})",
                met(sp["planned"], "planned"),
            )
        )
    if "huge" in report:
        h = report["huge"]
        rows.append(
            (
                f"{h['shape'][0]}x{h['shape'][1]} ({h['unknowns'] / 1e6:.1f}M unknowns): "
                f"{h['via_points']} fields",
                f"{_ms(h['total_s'])}, peak {h['peak_rss_gib']:.1f} GiB",
                met(h["peak_rss_gib"] < 24, "fits 24 GiB"),
            )
        )
    for c in report["cache"]:
        rows.append(
            (
                f"cache {c['map']} ({c['via_points']} fields, {c['file_mib']:.1f} MiB): "
                "cold / warm",
                f"{_ms(c['cold_s'])} / {_ms(c['warm_s'])}",
                "",
            )
        )
    return rows


def _print_table(title: str, rows: list[tuple[str, str, str]], machine: dict[str, Any]) -> None:
    table = Table(
        title=title,
        caption=f"{machine['cpu']}, {machine['cores']} cores, "
        f"{machine['ram_gib']} GiB RAM, scipy {machine['scipy']}",
    )
    for column in ("measure", "figure", "target"):
        table.add_column(column)
    for row in rows:
        table.add_row(*row)
    Console().print(table)


@app.command("harmonic")
def harmonic(
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the report here.")] = None,
    quick: Annotated[bool, typer.Option(help="Small sizes (seconds; for tests).")] = False,
) -> None:
    """Time the harmonic controllers on small, large and huge maps; check descent; cache."""
    from rich.progress import Progress

    from varauto.benchmarks.harmonic import HarmonicBench, run

    check_output(json_out)
    bench = HarmonicBench.quick() if quick else HarmonicBench()
    with Progress(console=Console(stderr=True), transient=True) as progress:
        task = progress.add_task("harmonic", total=bench.steps())

        def step(label: str) -> None:
            progress.update(task, description=label, advance=1)

        with fail_on_bad_input():
            report = run(bench, step)
    report["quick"] = quick
    _print_table(
        "Harmonic controllers" + (" (quick)" if quick else ""),
        harmonic_rows(report),
        report["machine"],
    )
    if json_out is not None:
        write_json(json_out, report)


def learn_rows(report: dict[str, Any]) -> list[tuple[str, str, str]]:
    """``(measure, figure, target)`` rows of the learning report, for the table."""
    rows, targets = [], report["targets"]
    ref = report["reference"]
    graph, standard = ref["graph"], ref["standard_python_updates_per_s"]

    def versus(rate: float) -> str:
        return f"{rate:,.0f} /s ({rate / standard:.2f}x standard)"

    rows.append((f"{graph}: standard SMDP update, plain Python (reference)", f"{standard:,.0f} /s",
                 ""))
    rows.append((f"{graph}: standard SMDP update, numba loop",
                 versus(ref["standard_numba_updates_per_s"]), ""))
    rows.append((f"{graph}: standard SMDP update, numpy batch of {ref['standard_numpy_agents']}",
                 versus(ref["standard_numpy_updates_per_s"]), ""))
    goal = targets["qlearner_vs_standard"]
    rows.append((f"{graph}: QLearner.update(record=False), bounds on, same run",
                 versus(ref["qlearner_updates_per_s"]),
                 met(ref["qlearner_vs_standard"] >= goal, f">= {goal:g}x")))
    rows.append((f"{graph}: QLearner.update, record built, same run",
                 versus(ref["qlearner_record_updates_per_s"]), ""))
    bounded = ref["bounded_python_updates_per_s"]
    rows.append((f"{graph}: bounded update, plain Python (the project's)", versus(bounded), ""))
    goal = targets["batch_vs_bounded"]
    rows.append((f"{graph}: BatchQLearner, every agent the same transitions",
                 f"{ref['batch_updates_per_s']:,.0f} /s ({ref['batch_vs_bounded']:.1f}x bounded)",
                 met(ref["batch_vs_bounded"] >= goal, f">= {goal:g}x bounded")))
    rows.append((f"{graph}: BatchQLearner from scratch, decisions, same run",
                 f"{ref['batch_decisions_per_s']:,.0f} /s "
                 f"({ref['batch_decisions_per_s'] / bounded:.1f}x bounded)", ""))
    rate = ref["train_decisions_per_s"]
    rows.append((f"{graph}: whole decisions in train, same run", f"{rate:,.0f} /s",
                 met(rate >= targets["decision_per_s"], ">= 300k/s")))
    before, after = ref["load_average"]
    rows.append((f"{graph}: load average (1 min) before / after", f"{before[0]:.2f} / "
                 f"{after[0]:.2f}", ""))
    for name, g in report["graphs"].items():
        learn = g["learn"]
        rows.append((f"{name}: QLearner.update(record=False) / with the record",
                     f"{g['learner']['update_per_s']:,.0f} / "
                     f"{g['learner']['update_record_per_s']:,.0f} /s", ""))
        decisions = g["learner"]["decision_per_s"]
        rows.append((f"{name}: whole decisions in train", f"{decisions:,.0f} /s",
                     met(decisions >= targets["decision_per_s"], ">= 300k/s")))
        rows.append(
            (
                f"{name}: BatchQLearner from scratch ({g['batch']['agents']} agents), decisions",
                f"{g['batch']['update_per_s']:,.0f} /s",
                "",
            )
        )
        rows.append(
            (
                f"{name}: episodes to the fastest route (median of {len(learn['episodes'])})",
                f"{learn['median_episodes']} ({_ms(learn['median_seconds'])}), "
                f"failed {learn['failed']}",
                "",
            )
        )
    for setting, v in report["loops"].items():
        rows.append(
            (f"commanded loop, {setting}: start states stuck", f"{v['stuck_start_states']:.0%}", "")
        )
    return rows


@app.command("learn")
def learn(
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the report here.")] = None,
    quick: Annotated[bool, typer.Option(help="Small sizes (seconds; for tests).")] = False,
) -> None:
    """Q-update throughput, episodes to learn each built-in map's task, the loop ablation."""
    from varauto.benchmarks.learn import run
    from varauto.smdp.world import make_world

    check_output(json_out)
    graphs = {name: make_world(name).graph for name in ("office", "loop", "mavhome-lab")}
    console = Console(stderr=True)
    with console.status("learning benchmark") as status:
        report = run(quick=quick, graphs=graphs, progress=lambda line: status.update(line))
    report["quick"] = quick
    _print_table("Learning" + (" (quick)" if quick else ""), learn_rows(report), report["machine"])
    if json_out is not None:
        write_json(json_out, report)


def web_rows(report: dict[str, Any]) -> list[tuple[str, str, str]]:
    """``(measure, figure, target)`` rows of the web report, for the table."""
    rows = []
    fps, p95 = report["targets"]["fps"], report["targets"]["p95_ms"]
    for r in report["results"]:
        n = r["clients"]
        rows.append((f"{n} client(s): frames/s per client (min, mean)",
                     f"{r['fps_min']:.1f}, {r['fps_mean']:.1f}",
                     met(r["fps_min"] >= fps, f">= {fps:.0f}")))
        for kind in ("joystick", "subgoal"):
            lat = r[f"{kind}_latency"]
            rows.append((f"{n} client(s): {kind} command to frame, p50 / p95 (n={lat['n']})",
                         f"{lat.get('p50_ms', 0):.1f} / {lat.get('p95_ms', 0):.1f} ms",
                         met(lat.get("p95_ms", 0) <= p95, f"p95 <= {p95:.0f} ms")))
    job = report["train_job"]
    limit = job["targets"]["seconds"]
    full = job["episodes"] >= job["targets"]["episodes"]  # the target is for 100,000
    rows.append((f"training job of {job['episodes']:,} episodes ({job['episodes_per_s']:,}/s)",
                 f"{job['seconds']:.2f} s",
                 met(job["seconds"] <= limit, f"<= {limit:g} s") if full
                 else f"<= {limit:g} s for {job['targets']['episodes']:,}: not run"))
    gap = job["targets"]["gap_ms"]  # a short job holds few frames: judge by the gaps
    rows.append(("frames during the job: per second, longest gap",
                 f"{job['frames_per_s']:.1f}, {job['longest_frame_gap_ms']:.0f} ms",
                 met(job["longest_frame_gap_ms"] <= gap, f"gap <= {gap:.0f} ms")))
    c = report["frame_cost"]
    fast, live = c["targets"]["speedup"], c["live"]
    rows.append((f"frame, changes only vs everything in every frame ({c['map']}, still)",
                 f"{c['once_us']:.0f} vs {c['every_frame_us']:.0f} us ({c['speedup']:.1f}x)",
                 met(c["speedup"] >= fast, f"about {fast:.0f}x")))
    rows.append((f"frame while the robot runs at x{live['speed']:g} ({live['frames']} frames)",
                 f"{live['once_us']:.0f} vs {live['every_frame_us']:.0f} us "
                 f"({live['speedup']:.1f}x)", met(live["speedup"] >= fast, f"about {fast:.0f}x")))
    rows.append(("frame with every part changed (the worst case)",
                 f"{c['all_parts_us']:.0f} us, {c['all_parts_bytes']:,} B", ""))
    rows.append(("frame size, changes only vs everything in every frame",
                 f"{c['once_bytes']:,} vs {c['every_frame_bytes']:,} B ({c['size_ratio']:.0%})",
                 met(c["size_ratio"] <= c["targets"]["size_ratio"], "about 50%")))
    return rows


@app.command("web")
def web(
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the report here.")] = None,
    clients: Annotated[str, typer.Option(help="Client counts, comma-separated.")] = "1,10",
    seconds: Annotated[float, typer.Option(help="Seconds of frames counted per count.")] = 5.0,
    trials: Annotated[int, typer.Option(help="Commands timed per kind and count.")] = 15,
    quick: Annotated[bool, typer.Option(help="Small sizes (seconds; for tests).")] = False,
) -> None:
    """The web app on loopback: frames per second per client, command-to-frame latency."""
    from varauto.benchmarks.web import WebBench, run

    with fail_on_bad_input():
        if json_out is not None and output_problem(json_out) is not None:
            raise ValueError(f"{json_out}: {output_problem(json_out)}")
        counts = tuple(int(c) for c in clients.split(",") if c.strip())
        if not counts or min(counts) < 1 or max(counts) > 50:
            raise ValueError(f"--clients {clients!r}: give counts between 1 and 50")
        if not (0 < seconds <= 120) or not (1 <= trials <= 200):
            raise ValueError("--seconds must be in (0, 120] and --trials in [1, 200]")
    bench = WebBench.quick() if quick else WebBench(counts, seconds, trials)
    console = Console(stderr=True)
    with console.status("web benchmark") as status:
        report = run(bench, progress=lambda line: status.update(line))
    report["quick"] = quick
    _print_table("Web app" + (" (quick)" if quick else ""), web_rows(report), report["machine"])
    if json_out is not None:
        write_json(json_out, report)


@app.command("backends")
def backends(
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the report here.")] = None,
    quick: Annotated[bool, typer.Option(help="Small sizes (seconds; for tests).")] = False,
) -> None:
    """Training runs per second: in-process, process pool (1, 2 workers), local Ray."""
    from varauto.benchmarks.backends import run

    check_output(json_out)
    console = Console(stderr=True)
    with console.status("backends benchmark") as status:
        sizes = {"runs": 6, "episodes": 20} if quick else {}
        report = run(**sizes, progress=lambda line: status.update(line))
    report["quick"] = quick
    rows = [(f"{r['backend']}: {report['runs']} runs of {report['episodes']} episodes",
             f"{r['runs_per_s']:.2f} runs/s ({r['speedup_over_serial']:.2f}x serial)",
             met(r["same_results"], "the same results as serial"))
            for r in report["results"]]
    _print_table("Backends" + (" (quick: small budgets)" if quick else ""), rows,
                 report["machine"])
    if json_out is not None:
        write_json(json_out, report)


@app.command("startup")
def startup(
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the report here.")] = None,
    repeats: Annotated[int, typer.Option(min=1, max=50, help="Runs of each command.")] = 7,
) -> None:
    """Time 'varauto --help' against 'python -c "import typer, rich, numpy"'."""
    from varauto.benchmarks.startup import run

    check_output(json_out)
    report = run(repeats)
    rows = [
        ('python -c "import typer, rich, numpy"', _ms(report["baseline_s"]), ""),
        (
            "varauto --help",
            f"{_ms(report['help_s'])} ({report['ratio']:.1f}x)",
            met(report["met"], f"<= {report['target_ratio']:g}x"),
        ),
    ]
    _print_table("Start-up", rows, report["machine"])
    if json_out is not None:
        write_json(json_out, report)


@app.command("building")
def building(
    source: Annotated[str, typer.Argument(metavar="MAP", help="A map file (a ROS map.yaml).")],
    episodes: Annotated[int, typer.Option(min=1, help="Episodes of the train run.")] = 300,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the report here.")] = None,
) -> None:
    """A building from cold: 'varauto train MAP' against one plain CHOLMOD factorisation of
    the same grid, in time and in peak memory (each in a fresh process)."""
    from varauto.benchmarks.building import run

    check_output(json_out)
    with fail_on_bad_input():
        load_map(source)
    console = Console(stderr=True)
    with console.status(f"building benchmark on {source}"):
        report = run(source, episodes)
    ref, ours = report["reference"], report["varauto"]
    coarse = (f", coarsened to {report['grid_resolution_m']:g} m ({report['grid_cells']:,} cells)"
              if report["grid_cells"] != report["cells"] else "")
    rows = [
        (f"CHOLMOD factorisation, {ref['unknowns']:,} unknowns", f"{ref['factorise_s']:.2f} s, "
         f"{ref['peak_rss_mib']:.0f} MiB peak", "reference"),
        (f"varauto train, {episodes} episodes, caches cold",
         f"{ours['wall_s']:.2f} s ({report['time_ratio']:.2f}x)",
         met(report["time_ratio"] <= 1.5, "<= 1.5x")),
        ("varauto train, peak memory", f"{ours['peak_rss_mib']:.0f} MiB "
         f"({report['memory_ratio']:.2f}x)", met(report["memory_ratio"] <= 1.25, "<= 1.25x")),
    ]
    _print_table(f"Building {report['map']} ({report['cells']:,} cells at "
                 f"{report['resolution_m']:g} m{coarse}; {report['via_points']} via points)",
                 rows, report["machine"])
    if json_out is not None:
        write_json(json_out, report)
