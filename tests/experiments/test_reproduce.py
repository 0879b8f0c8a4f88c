"""``varauto reproduce``: the paper's outcomes, the report's links, determinism, bad input."""

from __future__ import annotations

import json
import re


def test_task_modification_one_subgoal_changes_the_route(quick_run):
    tm = quick_run["results"]["task_modification"]
    assert tm["subgoal"] not in tm["route_before"]
    assert tm["passes_subgoal"] is True
    assert tm["subgoal"] in tm["route_after"]
    assert tm["reached_goal"] is True
    assert tm["route_after"][-1] == tm["route_before"][-1]


def test_commanded_loop_is_executed_then_filtered_unless_unbounded(quick_run):
    lf = quick_run["results"]["loop_filtering"]
    assert lf["loop_executed_while_commanded"] is True
    assert lf["user_reward_reached_bound"] is True
    assert lf["loop_free_after"] is True
    assert lf["route_after"][-1] == lf["route_before"][-1]
    assert lf["loop_free_after_unbounded"] is False
    assert lf["route_after_unbounded"][-1] != lf["route_before"][-1]


def test_multi_level_avoids_the_discouraged_point_and_gets_faster(quick_run):
    ml = quick_run["results"]["multi_level"]
    assert ml["discouraged"] in ml["example"]["before"]["route"]
    assert ml["discouraged"] not in ml["example"]["after"]["route"]
    assert set(ml["maps"]) == {"mavhome-lab", "ring-3-0", "rooms-3x3-0", "rooms-3x3-1"}
    assert ml["unsafe_steps"] == 0
    for name, stats in ml["maps"].items():
        assert stats["seeds"] == ml["seeds"]
        assert stats["fall_ci95"][0] <= stats["fall_s"] <= stats["fall_ci95"][1]
        if name.startswith("rooms"):  # on mavhome-lab the discouraged via-003 is on the
            assert stats["after_s"] < stats["before_s"]  # fastest route
        elif name.startswith("ring"):  # two ways round of the same time (1.01x): a steered
            # leg on the slower one is kept (within max_detour, docs/model.md §4.4), so in
            # the quick run the fall is within its noise (20 seeds: 55.9 -> 55.0 s)
            assert stats["fall_ci95"][1] > 0
    assert ml["maps"]["mavhome-lab"]["avoids_discouraged_after"] >= 0.5
    assert ml["maps"]["rooms-3x3-0"]["legs_with_two_segment"] > 0


def test_joystick_teaching_is_safe_and_measured_against_autonomous_learning(quick_run):
    jt = quick_run["results"]["joystick_teaching"]
    assert jt["collisions"] == 0
    assert jt["steered_legs"] > 0 and jt["moved_steps"] > 0
    assert all(len(v) == jt["seeds"] for v in jt["stays"].values())
    assert jt["ratio_ci95"][0] <= jt["ratio_autonomous_over_joystick"] <= jt["ratio_ci95"][1]
    assert "joystick_teaching.png" in (quick_run["out"] / "report.md").read_text()


def test_speedup_reports_every_method_under_every_user_with_intervals(quick_run):
    sp = quick_run["results"]["speedup"]
    assert sp["maps"], "no map was run"
    for m in sp["maps"].values():
        assert set(m["users"]) == {"oracle", "random", "adversary", "loop"}
        for row in m["table"].values():
            assert set(row) == set(sp["families"])
            for stats in row.values():
                stays = stats["episodes_to_stay_optimal"]
                firsts = stats["episodes_to_first_optimal"]
                assert len(stays) == len(firsts) == len(stats["total_time_s"]) == sp["seeds"]
                assert all(f <= s for f, s in zip(firsts, stays, strict=True))
                assert stats["ci95"][0] <= stats["mean"] <= stats["ci95"][1]
                assert stats["time_ci95"][0] <= stats["time_mean"] <= stats["time_ci95"][1]
                lo, hi = stats["final_success_ci95"]
                assert lo <= stats["final_success"] <= hi
        assert m["headline"]["full_within_best_peer"] == (
            m["headline"]["full_mean"] <= m["headline"]["best_peer_ci95"][1])
        zero = m["headline"]["zero_start"]  # the ablation without the hop-count prior
        assert zero["full_mean"] == m["table"]["oracle"]["full_zero"]["mean"]
        assert "q_init=0" in zero["best_peer_label"]
    assert set(sp["flags"]) >= {"full_within_best_peer",
                                "full_loop_free_under_loop_and_adversary"}


def test_the_unbounded_ablation_fails_under_the_loop_user(quick_run):
    for m in quick_run["results"]["speedup"]["maps"].values():
        assert m["table"]["loop"]["unbounded"]["final_success"] < 1.0


def test_adversary_never_makes_a_loop_and_the_goal_is_reached(quick_run):
    rb = quick_run["results"]["robustness"]
    assert rb["adversary_never_loops"] is True  # the default settings' case
    assert rb["cases"]["adversary_default"]["settings"] == {}
    assert rb["random_default_never_loops"] is True
    assert rb["adversary_goal_always_reached_after"] is True
    assert rb["cases"]["adversary_unbounded"]["loop_free_at_end"] < 1.0


def test_a_random_users_commands_fade_with_the_normalised_f(quick_run):
    rb = quick_run["results"]["robustness"]
    assert rb["random_normalised_stays_optimal"] is True
    assert rb["cases"]["random_normalised"]["never_a_loop"] == 1.0


def test_report_links_every_figure_and_only_existing_pngs(quick_run):
    out = quick_run["out"]
    report = (out / "report.md").read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert links, "the report embeds no figure"
    for link in links:
        assert not link.startswith("/"), f"{link} is not a relative link"
        assert (out / link).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(links) == {p.name for p in out.glob("*.png")}
    for section in ("Task modification", "Filtering inconsistent commands", "Multi-level",
                    "Speed-up", "Robustness"):
        assert f"## {section}" in report
    assert report.count("**Paper vs this run.**") == 5


def test_two_runs_of_one_experiment_give_identical_results(tmp_path, cli):
    texts = []
    for name in ("a", "b"):
        result = cli("reproduce", "loop-filtering", "--out", str(tmp_path / name),
                         "--quick", "--seeds", "2")
        assert result.exit_code == 0, result.output
        texts.append((tmp_path / name / "results.json").read_bytes())
    assert texts[0] == texts[1]
    assert json.loads(texts[0])["experiments"] == ["loop-filtering"]


def test_unknown_experiment_is_bad_input(tmp_path, cli):
    result = cli("reproduce", "fig-12", "--out", str(tmp_path / "out"))
    assert result.exit_code == 2
    assert "'fig-12' is not one of" in result.output
    assert not (tmp_path / "out").exists()


def test_seeds_below_one_is_bad_input(tmp_path, cli):
    result = cli("reproduce", "speedup", "--out", str(tmp_path / "out"), "--seeds", "0")
    assert result.exit_code == 2
    assert "--seeds 0" in result.output
    assert not (tmp_path / "out").exists()


def test_a_missing_or_bad_map_file_is_bad_input_before_any_work(tmp_path, cli):
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: nowhere.pgm\nresolution: -1\n", encoding="utf-8")
    for path, reason in ((tmp_path / "gone.yaml", "no such file"), (bad, "resolution")):
        result = cli("reproduce", "speedup", "--out", str(tmp_path / "out"), "--map", str(path))
        assert result.exit_code == 2, result.output
        assert result.output.startswith(f"error: {path}") and reason in result.output
        assert "Traceback" not in result.output
        assert not (tmp_path / "out").exists()


def test_unwritable_folder_is_bad_input_and_nothing_is_written(tmp_path, cli):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder", encoding="utf-8")
    for out in (blocker, blocker / "below"):
        result = cli("reproduce", "multi-level", "--out", str(out), "--quick")
        assert result.exit_code == 2, result.output
        assert str(out) in result.output
    assert blocker.read_text(encoding="utf-8") == "not a folder"


def test_no_greedy_loop_at_any_boundary_with_the_default_settings(quick_run):
    lf = quick_run["results"]["loop_freedom"]
    assert lf["default_boundaries"] > 0 and lf["default_greedy_loop_boundaries"] == 0
    rows = [r for r in lf["rows"] if r["settings"] == "default"]
    assert {r["user"].split(":")[0] for r in rows} == {"loop", "random", "adversary"}
    assert all(r["v_start_stayed_positive"] == r["seeds"] for r in rows)


def test_the_subgoal_study_has_every_variant_and_map(quick_run):
    ss = quick_run["results"]["subgoal_sensitivity"]
    assert len({r["variant"] for r in ss["rows"]}) == 5
    assert all(r["loop_free"] == r["trials"] for r in ss["rows"])


def test_the_command_cost_study_runs_in_all(quick_run):
    cc = quick_run["results"]["command_cost"]
    assert len(cc["curves"]) == 4 and cc["trials_with_a_prediction"] > 0
    assert "command-cost: kept iff detour factor < max_detour" in quick_run["output"]
