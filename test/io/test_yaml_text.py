"""The project's one YAML loader: duplicate keys, alias bombs and recursive aliases refused
with one line; every YAML reader of crossover_twin goes through it."""

from __future__ import annotations

import ast
import resource
import time
from pathlib import Path

import pytest
import yaml

from crossover_twin.errors import BagError, ConfigError, config_error, shown
from crossover_twin.io.yaml_text import MAX_ALIASES, MAX_NODES, parse_yaml

ROOT = Path(__file__).resolve().parents[2]


def _bomb(levels: int = 9, width: int = 9) -> str:
    lines = ["a0: &a0 [" + ", ".join(['"lol"'] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


def test_duplicate_key_names_file_key_and_both_lines() -> None:
    text = "voids:\n  - line: down\n    gap_mm: 1.0\n    gap_mm: 40.0\n"
    with pytest.raises(ConfigError) as ei:
        parse_yaml(text, "deg.yaml")
    msg = str(ei.value)
    assert msg.startswith("deg.yaml: line 4: duplicate key 'gap_mm' (first at line 3")
    assert "\n" not in msg
    # the same key in two different mappings is fine
    ok = parse_yaml("a: {gap_mm: 1}\nb: {gap_mm: 2}\n", "x.yaml")
    assert ok == {"a": {"gap_mm": 1}, "b": {"gap_mm": 2}}


def test_duplicate_keys_of_equal_value_and_flow_mappings_are_refused() -> None:
    for text in ("{side: cess, side: 6ft}\n", "1: a\n1.0: b\n", "? [1]\n: a\n? x\n: b\nx: c\n"):
        with pytest.raises(ConfigError, match="duplicate key"):
            parse_yaml(text, "f.yaml")


def test_merge_keys_may_be_overridden() -> None:
    doc = parse_yaml("base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  x: 3\n", "f.yaml")
    assert doc["c"] == {"x": 3, "y": 2}


def test_alias_bomb_is_refused_early_without_memory() -> None:
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as ei:
        parse_yaml(_bomb(), "bomb.yaml")
    assert time.perf_counter() - t0 < 1.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 50_000  # kB
    msg = str(ei.value)
    assert msg.startswith("bomb.yaml: line ") and f"more than {MAX_NODES} nodes" in msg
    assert len(msg) < 200


def test_expansion_below_the_limit_is_read_as_plain_safe_load() -> None:
    text = _bomb(levels=4, width=9)  # 9**4 = 6561 strings
    assert parse_yaml(text, "f.yaml") == yaml.safe_load(text)


def test_too_many_aliases_and_recursive_aliases() -> None:
    many = "a: &a 1\nb: [" + ", ".join(["*a"] * (MAX_ALIASES + 1)) + "]\n"
    with pytest.raises(ConfigError, match=f"more than {MAX_ALIASES} aliases"):
        parse_yaml(many, "f.yaml")
    with pytest.raises(ConfigError, match="inside its own anchor"):
        parse_yaml("a: &a [1, *a]\n", "f.yaml")


def test_syntax_errors_and_the_error_class() -> None:
    with pytest.raises(ConfigError, match=r"^f.yaml: not valid YAML at line 2"):
        parse_yaml("a: [1,\n", "f.yaml")
    with pytest.raises(BagError, match="duplicate key"):
        parse_yaml("a: 1\na: 2\n", "metadata.yaml", BagError)
    with pytest.raises(ConfigError, match="not valid YAML .*special characters"):
        parse_yaml("a: \x00\n", "f.yaml")
    with pytest.raises(ConfigError, match="undefined alias"):
        parse_yaml("a: *nope\n", "f.yaml")


def test_error_lines_show_at_most_80_characters_of_a_value() -> None:
    big = parse_yaml(_bomb(levels=5, width=9), "f.yaml")["a4"]  # 59049 strings, nested
    t0 = time.perf_counter()
    msg = str(config_error("voids[0].gap_mm", big, "a number", "deg.yaml"))
    assert time.perf_counter() - t0 < 0.1
    assert msg.startswith("deg.yaml: voids[0].gap_mm = [[[") and msg.endswith("(allowed: a number)")
    value = msg.split(" = ", 1)[1].split(" is not allowed")[0]
    assert len(value) <= 80 and value.endswith("...")
    assert shown("x" * 1000).startswith("'xxx") and len(shown("x" * 1000)) == 80
    assert shown("a\nb") == "'a\\nb'"
    assert shown(1.5) == "1.5" and shown("left") == "'left'"


def test_shipped_config_reads_as_safe_load() -> None:
    for p in sorted((ROOT / "config").glob("*.yaml")):
        text = p.read_text(encoding="utf-8")
        assert parse_yaml(text, str(p)) == yaml.safe_load(text), p.name


def test_every_yaml_reader_uses_the_strict_loader() -> None:
    """No yaml.load / safe_load / full_load / compose in crossover_twin/ outside yaml_text.py."""
    banned = {"load", "safe_load", "full_load", "unsafe_load", "load_all", "safe_load_all", "compose"}
    found = []
    for f in sorted((ROOT / "crossover_twin").rglob("*.py")):
        if f.name == "yaml_text.py":
            continue
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id == "yaml"
                and node.func.attr in banned
            ):
                found.append(f"{f.relative_to(ROOT)}:{node.lineno}: yaml.{node.func.attr}")
    assert not found, found


_EDGE_DOCS = (
    "a: 1\nb: [1.5, -2e3, .inf, .nan, 0x1f, 0o17, 1_000]\nc: {d: ~, e: yes, f: 2001-12-14}\n",
    "base: &b {x: 1, y: [1, 2]}\nc:\n  <<: *b\n  x: 3\nd: *b\n",
    "text: |\n  two\n  lines\nfolded: >\n  one\n  line\nq: 'it''s'\ndq: \"tab\\there\"\n",
    "- !!str 12\n- !!float 1\n- ? complex key\n  : pair\n- 1:20\n",
    "\ufeffkey: value with é and \u00e9\r\nother: 2\r\n",
)


def test_libyaml_and_python_loaders_agree() -> None:
    """The libyaml-parsed path gives the same data and the same refusals as the pure-Python one."""
    from crossover_twin.io import yaml_text

    if yaml_text._StrictCLoader is None:
        pytest.skip("PyYAML without libyaml: only the pure-Python loader exists")
    for text in _EDGE_DOCS + (_bomb(levels=3, width=4),):
        py = yaml_text.StrictSafeLoader(text).get_single_data()
        c = yaml_text._StrictCLoader(text).get_single_data()
        assert c == py and type(c) is type(py), text
        assert parse_yaml(text, "f.yaml") == yaml.safe_load(text)
    refused = ("a: 1\na: 2\n", "a: &a [1, *a]\n", _bomb(), "a: [1,\n", "a: *nope\n", "a: \x00\n",
               "a: b: c\n", "\tkey: 1\n")
    for text in refused:
        msgs = []
        for loader in (yaml_text._StrictCLoader, None):
            saved = yaml_text._StrictCLoader
            yaml_text._StrictCLoader = loader
            try:
                with pytest.raises(ConfigError) as ei:
                    parse_yaml(text, "f.yaml")
            finally:
                yaml_text._StrictCLoader = saved
            msgs.append(str(ei.value))
        assert msgs[0] == msgs[1], text
