"""The bad-input corpus: every case runs as a crossover-twin subprocess and must pass.

The cases run once per session in parallel (2 workers, the same runner as
``crossover-twin reliability``); each case is its own test so that a failure is named.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from crossover_twin.analysis.reliability import Result, corpus_dir, load_cases, run_all

CASES = load_cases()


@pytest.fixture(scope="session")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Result]:
    res = run_all(CASES, workers=2, workdir=tmp_path_factory.mktemp("bad_inputs"))
    return {r.case.name: r for r in res}


def test_corpus_size_and_kinds() -> None:
    """At least 30 cases, small (< 3 MB), most of them inputs that must be refused."""
    assert len(CASES) >= 30
    size = sum(f.stat().st_size for f in Path(corpus_dir()).rglob("*") if f.is_file())
    assert size < 3e6, f"corpus is {size / 1e6:.2f} MB"
    assert sum(c.expect == "error" for c in CASES) >= 30
    for prefix in ("bag_", "site_", "degradation_", "vehicles_", "twin_", "cli_", "control_"):
        assert any(c.name.startswith(prefix) for c in CASES), prefix


@pytest.mark.parametrize("name", [c.name for c in CASES])
def test_case(results: dict[str, Result], name: str) -> None:
    r = results[name]
    assert r.passed, f"{name}: {'; '.join(r.problems)} | exit {r.exit_code} | stderr: {r.stderr[-2000:]}"
    if r.case.expect == "error":
        assert r.exit_code not in (None, 0) and "Traceback" not in r.stderr


def test_runner_catches_bad_behaviour(tmp_path: Path) -> None:
    """The judge is not a rubber stamp: success on a bad input, a missing mention, a changed
    pre-existing output and a partial file are each reported."""
    from crossover_twin.analysis.reliability import Case, _judge, run_case

    ok = run_case(Case("v", tmp_path, "exit 0", ("--version",), expect="error"))
    assert not ok.passed and any("exit status 0" in p for p in ok.problems)
    miss = run_case(
        Case(
            "m",
            tmp_path,
            "wrong mention",
            ("stiffness", "--site", "atlantis", "--json", "{out}/s.json"),
            mentions={"value": "no-such-word"},
        )
    )
    assert not miss.passed and any("no-such-word" in p for p in miss.problems), miss.problems
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("changed\n")
    (out / ".p.json.x.tmp").write_text("{")
    c = Case("j", tmp_path, "judge", ("x",))
    probs = _judge(c, out, 2, "crossover-twin x: error: bad\n", ["keep.txt", ".p.json.x.tmp"])
    assert any("keep.txt" in p for p in probs) and any("temporary" in p for p in probs)
    assert any("output written" in p for p in probs)
    assert _judge(c, out, 2, "Traceback (most recent call last):\n  x\n", ["keep.txt"])


def test_judge_reports_an_option_that_changed_nothing(tmp_path: Path) -> None:
    """``output_differs``: two equal values (an --add that left the error where it was) fail."""
    import json

    from crossover_twin.analysis.reliability import KEEP_NAME, KEEP_TEXT, Case, _judge

    out = tmp_path / "out"
    out.mkdir()
    (out / KEEP_NAME).write_text(KEEP_TEXT, encoding="utf-8")
    c = Case("d", tmp_path, "differs", ("x",), expect="ok",
             output_differs={"r.json": ("steps.0.e", "steps.1.e")})
    (out / "r.json").write_text(json.dumps({"steps": [{"e": 2.3}, {"e": 2.3}]}))
    assert any("do not differ" in p for p in _judge(c, out, 0, "", [KEEP_NAME, "r.json"]))
    (out / "r.json").write_text(json.dumps({"steps": [{"e": 2.3}, {"e": 9.2}]}))
    assert _judge(c, out, 0, "", [KEEP_NAME, "r.json"]) == []
    (out / "r.json").write_text(json.dumps({"steps": [{"e": 2.3}]}))
    assert any("do not differ" in p for p in _judge(c, out, 0, "", [KEEP_NAME, "r.json"]))
