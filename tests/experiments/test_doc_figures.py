"""The docs' measured figures are the committed results' (docs/results/results.json): every
marked part is what ``varauto reproduce --report-only`` writes from that file."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from varauto.experiments.doc_figures import BLOCKS, DOCS, RESULTS, fill, stale

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def results() -> dict:
    return json.loads((ROOT / RESULTS).read_text(encoding="utf-8"))


@pytest.mark.parametrize("doc", DOCS, ids=str)
def test_every_marked_figure_is_the_committed_results(doc: Path, results: dict) -> None:
    assert stale(ROOT / doc, results) == [], (
        f"{doc}: figures differ from {RESULTS}: run `varauto reproduce --report-only "
        "--out docs/results`")


def test_every_writer_is_used_by_a_doc_and_its_part_is_not_empty() -> None:
    used = []
    for doc in DOCS:
        text = (ROOT / doc).read_text(encoding="utf-8")
        parts = re.findall(r"<!-- results: ([a-z0-9-]+) -->\n(.*?)<!-- /results -->", text, re.S)
        assert all(body.strip() for _, body in parts), doc
        used += [name for name, _ in parts]
    assert sorted(set(used)) == sorted(BLOCKS)


def test_a_changed_figure_is_caught_and_fill_puts_it_back(results: dict, tmp_path) -> None:
    text = (ROOT / "docs/experiments.md").read_text(encoding="utf-8")
    doc = tmp_path / "experiments.md"
    start = text.index("<!-- results: loop-freedom -->")
    end = text.index("<!-- /results -->", start)
    body = text[start:end]
    edited = body.replace(f"{results['loop_freedom']['default_boundaries']:,}", "47,999", 1)
    assert edited != body
    doc.write_text(text[:start] + edited + text[end:], encoding="utf-8")
    assert stale(doc, results) == ["loop-freedom"]
    assert fill(doc.read_text(encoding="utf-8"), results) == text  # outside the parts: kept


def test_an_unknown_part_names_the_doc_and_the_known_ones(results: dict) -> None:
    with pytest.raises(ValueError, match=r"notes.md: <!-- results: nope -->: no such part"):
        fill("a\n<!-- results: nope -->\nb\n<!-- /results -->\n", results, "notes.md")


def test_report_only_rewrites_a_doc_and_runs_nothing(results: dict, tmp_path, cli) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "results.json").write_text(json.dumps(results), encoding="utf-8")
    doc = tmp_path / "doc.md"
    doc.write_text("Loops: <!-- results: loop-freedom -->\nold\n<!-- /results -->.\n",
                   encoding="utf-8")
    result = cli("reproduce", "--report-only", "--out", str(out), "--doc", str(doc))
    assert result.exit_code == 0, result.output
    assert "old" not in doc.read_text(encoding="utf-8")
    assert f"{results['loop_freedom']['default_boundaries']:,}" in doc.read_text(encoding="utf-8")
    assert sorted(p.name for p in out.iterdir()) == ["results.json"]
    missing = cli("reproduce", "--report-only", "--out", str(tmp_path / "none"), "--doc",
                  str(doc))
    assert missing.exit_code == 2 and "results.json: cannot read" in missing.output
