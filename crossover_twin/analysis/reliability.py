"""Run the bad-input corpus (``test/bad_inputs/``) and write docs/reliability.md.

Each case directory holds its inputs and a ``case.yaml`` (format: tools/make_bad_inputs.py).
A case runs ``python -m crossover_twin.cli.main ARGV`` in a subprocess with a fresh output
directory that already holds one file (``keep.txt``). An ``expect: error`` case passes when

* the exit status is non-zero (and not a signal / timeout),
* stderr is exactly one non-empty line, with no ``Traceback``,
* that line contains every string listed under ``mentions`` (file, field, value, allowed ...),
* the output directory holds nothing but the untouched ``keep.txt`` (no half-written output,
  no temporary files left behind).

An ``expect: ok`` case (an oddity the twin tolerates and reports) passes when the exit status is
0, stderr has no ``Traceback``, the listed outputs exist and contain the listed strings, and no
temporary file is left in the output directory.
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from crossover_twin.errors import ConfigError, config_error
from crossover_twin.io.yaml_text import parse_yaml

KEEP_NAME = "keep.txt"
KEEP_TEXT = "written before the run; a failing command must leave it untouched\n"
TIMEOUT_S = 120.0
_EXPECT = ("error", "ok")


def corpus_dir() -> Path:
    """The committed corpus of the repository checkout (``test/bad_inputs``)."""
    return Path(__file__).resolve().parents[2] / "test" / "bad_inputs"


@dataclass(frozen=True)
class Case:
    """One bad-input case as described by its ``case.yaml``."""

    name: str
    """Directory name, e.g. "bag_truncated_half"."""
    path: Path
    """The case directory."""
    description: str
    """What is wrong with the input, one line."""
    argv: tuple[str, ...]
    """crossover-twin arguments with ``{case}``, ``{out}``, ``{corpus}`` placeholders."""
    expect: str = "error"
    """"error" (must be refused with one line) or "ok" (tolerated, reported)."""
    mentions: dict[str, str] = field(default_factory=dict)
    """What the error line must contain, keyed by role: file, field, value, allowed, what."""
    outputs: tuple[str, ...] = ()
    """Files (relative to the output directory) an "ok" case must write."""
    output_contains: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Strings each listed output file must contain ("ok" cases)."""
    output_differs: dict[str, tuple[str, str]] = field(default_factory=dict)
    """Per JSON output file, two dotted paths (e.g. ``steps.0.mean_abs_error_pct``) whose values
    must differ ("ok" cases: an option that must change the result)."""


@dataclass
class Result:
    """What happened when a case ran."""

    case: Case
    command: list[str]
    exit_code: int | None
    """Exit status; None when the run timed out."""
    stderr: str
    passed: bool
    problems: list[str]
    """Why the case failed (empty when it passed)."""
    wall_s: float
    """Wall time of the subprocess [s]."""
    out_files: list[str]
    """Files in the output directory afterwards (``keep.txt`` included)."""

    @property
    def error_line(self) -> str:
        lines = [ln for ln in self.stderr.splitlines() if ln.strip()]
        return lines[-1] if lines else ""


def load_case(path: Path) -> Case:
    """Read and check ``path/case.yaml``."""
    src = str(path / "case.yaml")
    try:
        text = (path / "case.yaml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{src}: cannot read case ({type(exc).__name__})") from None
    doc = parse_yaml(text, src)
    if not isinstance(doc, dict):
        raise config_error("<document>", type(doc).__name__, "a mapping", src)
    allowed = {"description", "argv", "expect", "mentions", "outputs", "output_contains", "output_differs"}
    for k in doc:
        if k not in allowed:
            raise config_error(str(k), doc[k], "keys " + ", ".join(sorted(allowed)), src)
    argv = doc.get("argv")
    if not isinstance(argv, list) or not argv or not all(isinstance(a, str | int | float) for a in argv):
        raise config_error("argv", argv, "a non-empty list of strings", src)
    expect = doc.get("expect", "error")
    if expect not in _EXPECT:
        raise config_error("expect", expect, ", ".join(_EXPECT), src)
    mentions = doc.get("mentions") or {}
    if not isinstance(mentions, dict):
        raise config_error("mentions", mentions, "a mapping role: text", src)
    oc = doc.get("output_contains") or {}
    if not isinstance(oc, dict):
        raise config_error("output_contains", oc, "a mapping file: [strings]", src)
    od = doc.get("output_differs") or {}
    if not isinstance(od, dict) or not all(isinstance(v, list) and len(v) == 2 for v in od.values()):
        raise config_error("output_differs", od, "a mapping file: [path, path] (two dotted JSON paths)", src)
    return Case(
        name=path.name,
        path=path,
        description=str(doc.get("description", "")),
        argv=tuple(str(a) for a in argv),
        expect=expect,
        mentions={str(k): str(v) for k, v in mentions.items()},
        outputs=tuple(str(o) for o in doc.get("outputs") or ()),
        output_contains={str(k): tuple(str(s) for s in v) for k, v in oc.items()},
        output_differs={str(k): (str(v[0]), str(v[1])) for k, v in od.items()},
    )


def load_cases(root: Path | None = None, only: Iterable[str] | None = None) -> list[Case]:
    """Every case under ``root`` (default: the committed corpus), sorted by name."""
    root = Path(root) if root is not None else corpus_dir()
    if not root.is_dir():
        raise ConfigError(f"{root}: bad-input corpus directory does not exist")
    cases = [load_case(p) for p in sorted(root.iterdir()) if (p / "case.yaml").is_file()]
    if only:
        want = set(only)
        unknown = want - {c.name for c in cases}
        if unknown:
            raise config_error("--case", sorted(unknown)[0], "a case directory name under " + str(root), None)
        cases = [c for c in cases if c.name in want]
    return cases


def _subst(text: str, case: Case, out: Path) -> str:
    return (
        text.replace("{case}", str(case.path))
        .replace("{out}", str(out))
        .replace("{corpus}", str(case.path.parent))
    )


def _listing(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob("*"))


def run_case(case: Case, workdir: Path | None = None, timeout_s: float = TIMEOUT_S) -> Result:
    """Run one case in a subprocess and judge it."""
    with tempfile.TemporaryDirectory(prefix=f"bad-{case.name}-", dir=workdir) as tmp:
        out = Path(tmp) / "out"
        out.mkdir()
        (out / KEEP_NAME).write_text(KEEP_TEXT, encoding="utf-8")
        cmd = [sys.executable, "-m", "crossover_twin.cli.main", *(_subst(a, case, out) for a in case.argv)]
        env = dict(os.environ)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env["CROSSOVER_TWIN_LOG_DIR"] = ""
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            env=env,
            cwd=tmp,
            start_new_session=True,
            text=True,
        )
        try:
            _stdout, stderr = proc.communicate(timeout=timeout_s)
            code: int | None = proc.returncode
        except subprocess.TimeoutExpired:
            # SIGTERM first: `up` forwards it to its nodes (own sessions) and stops them; then SIGKILL.
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                _stdout, stderr = proc.communicate(timeout=20.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                _stdout, stderr = proc.communicate()
            code = None
        wall = time.perf_counter() - t0
        files = _listing(out)
        problems = _judge(case, out, code, stderr, files, timeout_s)
    shown = ["crossover-twin", *(shlex.quote(_subst(a, case, Path("OUT"))) for a in case.argv)]
    return Result(case, shown, code, stderr, not problems, problems, wall, files)


def _judge(
    case: Case, out: Path, code: int | None, stderr: str, files: list[str], timeout_s: float = TIMEOUT_S
) -> list[str]:
    problems: list[str] = []
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if code is None:
        return [f"no exit within {timeout_s:.0f} s (killed)"]
    if "Traceback" in stderr:
        problems.append("stderr has a Python traceback")
    keep = out / KEEP_NAME
    if not keep.is_file() or keep.read_text(encoding="utf-8") != KEEP_TEXT:
        problems.append(f"{KEEP_NAME}, written before the run, was changed or removed")
    temp = [f for f in files if f.endswith(".tmp") or "partial" in f or Path(f).name.startswith(".")]
    if temp:
        problems.append("temporary files left behind: " + ", ".join(temp))
    if case.expect == "error":
        if code == 0:
            problems.append("exit status 0 for a bad input")
        elif code < 0:
            problems.append(f"killed by signal {-code}")
        if len(lines) != 1:
            problems.append(f"stderr has {len(lines)} lines, expected exactly one")
        line = lines[-1] if lines else ""
        lo = line.lower()
        for role, text in case.mentions.items():
            want = _subst(text, case, out)
            if want.lower() not in lo:
                problems.append(f"error line does not name the {role} {want!r}")
        extra = [f for f in files if f != KEEP_NAME]
        if extra:
            problems.append("output written although the command failed: " + ", ".join(extra))
    else:
        if code != 0:
            problems.append(f"exit status {code} for an input that should be tolerated")
        for o in case.outputs:
            if not (out / o).is_file():
                problems.append(f"output {o} missing")
        for o, texts in case.output_contains.items():
            p = out / o
            body = p.read_text(encoding="utf-8", errors="replace") if p.is_file() else ""
            for t in texts:
                if t not in body:
                    problems.append(f"output {o} does not contain {t!r}")
        for o, (a, b) in case.output_differs.items():
            va, vb = _json_at(out / o, a), _json_at(out / o, b)
            if va is None or vb is None or va == vb:
                problems.append(f"output {o}: {a} = {va!r} and {b} = {vb!r} do not differ")
    return problems


def _json_at(path: Path, dotted: str) -> object:
    """The value at a dotted path (``steps.0.name``) of a JSON file; None when absent."""
    import json

    try:
        node: object = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    for part in dotted.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def run_all(cases: Sequence[Case], workers: int = 2, workdir: Path | None = None) -> list[Result]:
    """Run cases in parallel (``workers`` subprocesses at a time); results in case order."""
    if workers < 1:
        raise config_error("workers", workers, "1 or more")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda c: run_case(c, workdir), cases))


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("`", "'").replace("\n", " ").strip()


@dataclass(frozen=True)
class FaultResult:
    """One fault-injection test of ``test/ros/test_ros_faults.py``, as pytest reported it."""

    name: str
    """Test id, e.g. "test_kill_node_mid_passage_is_restarted[recorder]"."""
    outcome: str
    """"pass", "fail", "error" or "skipped"."""
    wall_s: float
    """Wall time of the test [s]."""
    message: str = ""
    """First line of the failure / skip message ("" when it passed)."""


FAULT_TESTS = "test/ros/test_ros_faults.py"


def run_fault_tests(timeout_s: float = 1800.0) -> list[FaultResult]:
    """Run the kill -9 fault-injection tests in a pytest subprocess (DDS on localhost) and read
    their outcomes from its JUnit XML report (a file this function has pytest write)."""
    root = corpus_dir().parents[1]
    with tempfile.TemporaryDirectory(prefix="ct-faults-") as tmp:
        xml = Path(tmp) / "faults.xml"
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={xml}",
             FAULT_TESTS],
            cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout_s,
            check=False,
        )
        if not xml.exists():
            raise ConfigError(f"{FAULT_TESTS}: pytest wrote no report (could not run the fault tests)")
        return read_junit(xml)


def read_junit(path: Path) -> list[FaultResult]:
    """The test cases of a pytest JUnit XML report (written by our own pytest run)."""
    import xml.etree.ElementTree as ET  # our own pytest's report, not external data

    out: list[FaultResult] = []
    for tc in ET.parse(path).getroot().iter("testcase"):
        outcome, message = "pass", ""
        for tag, word in (("failure", "fail"), ("error", "error"), ("skipped", "skipped")):
            el = tc.find(tag)
            if el is not None:
                outcome = word
                text = (el.get("message") or el.text or "").strip()
                message = text.splitlines()[0][:200] if text else ""
                break
        out.append(FaultResult(tc.get("name", "?"), outcome, float(tc.get("time", "0")), message))
    return out


def _fault_section(faults: Sequence[FaultResult] | None) -> list[str]:
    head = ["## Fault injection (kill -9 across processes)", ""]
    if faults is None:
        return head + [
            f"Not run by this invocation (`crossover-twin reliability --faults` runs `{FAULT_TESTS}` "
            "and lists each test here).",
            "",
        ]
    n_ok = sum(f.outcome == "pass" for f in faults)
    lines = head + [
        f"`{FAULT_TESTS}`, run by this command: **{n_ok} of {len(faults)} pass**. Each "
        "`test_kill_node_mid_passage_is_restarted[NODE]` starts `crossover-twin up` (small plain site, two "
        "passages, recorder on), kills NODE with SIGKILL at a moment read from the graph itself, and checks: "
        "the launcher's death report and restart, exit 0 after both passages, a readable bag, exactly one "
        "BearerMotion per passage id and no Imu sample twice; for the recorder, the killed bag is left as "
        "it was, recovered beside it, and the restarted recorder's segment is complete; for track_simulator, "
        "the restarted node reloads the latest DegradationState from its state file. "
        "`test_nodes_die_with_a_killed_launcher`: a SIGKILLed launcher leaves no node running.",
        "",
        "| test | result | s | message |",
        "|---|---|---|---|",
    ]
    for f in faults:
        verdict = "pass" if f.outcome == "pass" else f"**{f.outcome.upper()}**"
        lines.append(f"| `{f.name}` | {verdict} | {f.wall_s:.1f} | {_cell(f.message)} |")
    return lines + [""]


def render(
    results: Sequence[Result],
    command: str,
    root: Path | None = None,
    wall_s: float | None = None,
    workers: int = 2,
    faults: Sequence[FaultResult] | None = None,
) -> str:
    """docs/reliability.md: every case, what happened, pass or fail; then links to the other parts."""
    root = Path(root) if root is not None else corpus_dir()
    n_ok = sum(r.passed for r in results)
    n_err = sum(r.case.expect == "error" for r in results)
    lines: list[str] = [
        "# Reliability and security",
        "",
        f"Generated by `{command}` — do not edit by hand.",
        "",
        f"Each case is one `python -m crossover_twin.cli.main ...` subprocess, {workers} at a time"
        + (f"; this run took {wall_s:.0f} s of wall time" if wall_s is not None else "")
        + " (the `s` column is each case's wall time, mostly Python start-up and imports; it grows with the "
        "machine's load).",
        "",
        "## Bad-input corpus",
        "",
        f"{len(results)} cases in `test/bad_inputs/` (built by `tools/make_bad_inputs.py` from the committed "
        "example bag and config files); **"
        f"{n_ok} of {len(results)} pass**. {n_err} cases must be refused: non-zero exit, exactly one stderr "
        "line naming what the case lists (file, field, value, allowed range), no traceback, and the output "
        "directory left as it was (a file written there before the run stays untouched, nothing new or "
        f"temporary appears). {len(results) - n_err} cases are oddities a twin running on site data must "
        "tolerate (NaN samples, clock jumps, duplicate stamps, unknown topics, a missing sensors.yaml "
        "with the latched layout topic present, and controls): exit 0 and the oddity reported in the "
        "output; the same bags are refused by `process --strict`.",
        "",
        "Paths in the error lines below are shortened: `CASE` is the case directory, `OUT` the output "
        "directory.",
        "",
        "| case | what is wrong | expect | exit | stderr (last line) | s | result |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        line = r.error_line
        for token, short in ((str(r.case.path), "CASE"), (str(root), "CORPUS")):
            line = line.replace(token, short)
        if "/bad-" in line:
            import re

            line = re.sub(r"/\S*/bad-[^/\s]+/out", "OUT", line)
        if len(line) > 300:
            line = line[:297] + "..."
        verdict = "pass" if r.passed else "**FAIL**: " + "; ".join(r.problems)
        lines.append(
            f"| `{r.case.name}` | {_cell(r.case.description)} | {r.case.expect} | "
            f"{'timeout' if r.exit_code is None else r.exit_code} | "
            f"{_cell(line) and '`' + _cell(line) + '`'} | "
            f"{r.wall_s:.1f} | {_cell(verdict)} |"
        )
    failed = [r for r in results if not r.passed]
    if failed:
        lines += ["", "Failed: " + ", ".join(f"`{r.case.name}`" for r in failed)]
    lines += [
        "",
        "Commands of the cases (`crossover-twin` = `python -m crossover_twin.cli.main`):",
        "",
    ]
    for r in results:
        lines.append(f"* `{r.case.name}`: `{' '.join(r.command).replace(str(root), 'CORPUS')}`")
    lines += [
        "",
        "## Property tests",
        "",
        "`test/property/` (hypothesis, bounded example counts): site, degradation, vehicles and twin.yaml "
        "parsing of random documents and mutations of the shipped files, and bag ingest of randomly "
        "truncated / byte-flipped MCAP files and random Imu field values. Each asserts that the code "
        "either succeeds or raises `TwinError`. Run: `.venv/bin/python -m pytest -q test/property`.",
        "",
        "## Security audit",
        "",
        "`test/test_security_audit.py` scans the source tree for `yaml.load` without a safe loader, "
        "`yaml.unsafe_load`, `pickle`/`marshal`/`shelve`, `eval`/`exec`, `subprocess` or `Popen` with "
        "`shell=True`, `os.system` and `np.load(..., allow_pickle=True)`, and checks that names from bags "
        "cannot make us write outside the output directory (`crossover_twin/io/safe_paths.py`; sensor "
        "ids such as `../../etc/x` or `/tmp/evil` are refused by the layout check, see the corpus cases "
        "`bag_sensors_yaml_malicious_id`, `bag_sensors_yaml_absolute_id`, `bag_metadata_path_escape`).",
        "",
    ]
    lines += _fault_section(faults)
    lines += [
        "## Sustained load",
        "",
        "Not run by this command: 80 sensors × 400 Hz for 10 minutes into the recorder is "
        "`bench/bench_load.py` (lost samples at 5 and 10 min, CPU per process); its last measured "
        "numbers are in [docs/benchmarks.md](benchmarks.md), with the machine and the command. The "
        "SROS2 and localhost-DDS notes are in [docs/security.md](security.md).",
        "",
    ]
    return "\n".join(lines)
