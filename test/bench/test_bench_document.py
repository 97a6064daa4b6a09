"""bench/run.py's document: --merge replaces only the sections of the modules run."""

from __future__ import annotations

import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT))
from bench.run import _sections, render  # noqa: E402


def _row(name: str, ours: float) -> dict:
    return {"name": name, "what": "case", "ours_s": ours, "baseline": "b", "baseline_s": 2 * ours,
            "ratio": 2.0}


def test_merge_keeps_other_sections_with_their_own_date_and_command() -> None:
    first = render({"bench_a (full)": [_row("a1", 1.0)], "bench_b (full)": [_row("b1", 3.0)]}, "make bench")
    old = _sections(first)
    assert set(old) == {"bench_a", "bench_b"}
    keep = {k: v for k, v in old.items() if k != "bench_b"}
    second = render({"bench_b (quick)": [_row("b1", 0.5)]}, "python -m bench.run --only b --merge", keep)
    new = _sections(second)
    assert set(new) == {"bench_a", "bench_b"}
    assert new["bench_a"] == old["bench_a"]  # untouched, its own "Run on ... by `make bench`" line
    assert "by `make bench`" in new["bench_a"]
    assert new["bench_b"].startswith("## bench_b (quick)") and "| 0.5 |" in new["bench_b"]
    assert "| 3 |" not in new["bench_b"]
    assert second.index("## bench_a") < second.index("## bench_b")
    assert "the others are kept from earlier runs" in second.splitlines()[2]


def test_a_rows_text_is_a_fenced_block_kept_by_merge() -> None:
    row = {**_row("c1", 1.0), "text": "length | cost\n70 m | 0.03"}
    doc = render({"bench_c (full)": [row], "bench_d (full)": [_row("d1", 1.0)]}, "make bench")
    sec = _sections(doc)["bench_c"]
    assert "*c1*:\n\n```\nlength | cost\n70 m | 0.03\n```" in sec
    again = render({"bench_d (quick)": [_row("d1", 2.0)]}, "python -m bench.run --only d --merge",
                   {k: v for k, v in _sections(doc).items() if k != "bench_d"})
    assert _sections(again)["bench_c"] == sec


def test_targets_are_judged_from_the_rows_of_the_run_and_say_why_missed() -> None:
    """The targets section reads each target from its row of this run: met or missed by how
    much; a missed passage target carries the profile's solve share and the limit it implies;
    a target whose row did not run is marked, and --merge keeps the section of a run that had
    target rows when the next run has none."""
    passage = {**_row("passage_default_manchester_50_accurate", 0.4), "extra": {"realtime_factor_cpu": 6.0}}
    profile = {**_row("passage_profile_accurate", 1e-5),
               "extra": {"n": 2000, "t_step": 30e-6, "t_solve": 15e-6}}
    helper = {**_row("cli_help", 0.07)}
    doc = render({"bench_passage (full)": [passage], "bench_passage_profile (full)": [profile],
                  "bench_startup (full)": [helper]}, "make bench")
    sec = _sections(doc)["targets"]
    lines = {ln.split(" | ")[0].lstrip("| "): ln for ln in sec.splitlines() if ln.startswith("| ")}
    acc = lines["default crossover, Manchester, 50 m/s, default mesh: real time by CPU of the solve"]
    # 6x with the solve half the step: 12x if the rest were free; 10x needs the step at 0.6 of
    # today's, the solve staying at 0.5, so the rest must fall from 0.5 to 0.1 (5x)
    assert "no: missed by 1.67x" in acc and "(50 %)" in acc and "12.0x" in acc and "fall 5.0x" in acc
    assert "| yes |" in lines["`crossover-twin --help`"]
    assert "not run" in lines["the same on the fast mesh"]
    again = render({"bench_x (full)": [_row("x1", 1.0)]}, "python -m bench.run --only x --merge",
                   {k: v for k, v in _sections(doc).items()})
    assert _sections(again)["targets"] == sec


def test_a_partial_run_keeps_the_other_targets_lines_with_their_run() -> None:
    """A run measuring some targets re-judges those and keeps every other target's line of the
    previous table, with the date of the run it came from; a 20 s load row does not judge the
    10-minute targets."""
    helper = {**_row("cli_help", 0.07)}
    doc = render({"bench_startup (full)": [helper]}, "make bench")
    first = {ln.split(" | ")[0].lstrip("| "): ln for ln in _sections(doc)["targets"].splitlines()
             if ln.startswith("| ")}
    graph = {**_row("twin_graph_vs_fused_site", 1.1), "ratio": 0.40 / 1.1}
    load = {**_row("load_80x400", 6.6), "extra": {"lost": 0, "recorder_cores": 0.33, "duration_s": 20.0}}
    again = render({"bench_twin (full)": [graph], "bench_load (quick)": [load]},
                   "python -m bench.run --only twin --only load --merge",
                   {k: v for k, v in _sections(doc).items()})
    lines = {ln.split(" | ")[0].lstrip("| "): ln for ln in _sections(again)["targets"].splitlines()
             if ln.startswith("| ")}
    assert lines["`crossover-twin --help`"] == first["`crossover-twin --help`"]  # kept, its own run
    site = lines["a whole-site passage through the node graph (warm, repeated) against the fused solver"]
    assert "| 2.75 x the fused time | yes |" in site
    assert "not measured" in lines["80 x 400 Hz into the recorder for 10 minutes: samples lost"]
    full = {**load, "extra": {"lost": 12, "recorder_cores": 0.6, "duration_s": 600.0}}
    third = render({"bench_load (full)": [full]}, "python -m bench.run --only load --merge",
                   {k: v for k, v in _sections(again).items()})
    lines = {ln.split(" | ")[0].lstrip("| "): ln for ln in _sections(third)["targets"].splitlines()
             if ln.startswith("| ")}
    assert "no: missed by 12 samples" in lines["80 x 400 Hz into the recorder for 10 minutes: samples lost"]
    assert "no: missed by 1.20x" in lines["80 x 400 Hz into the recorder for 10 minutes: the recorder's CPU"]
    assert lines[site.split(" | ")[0].lstrip("| ")] == site  # the graph's line kept from the run before
