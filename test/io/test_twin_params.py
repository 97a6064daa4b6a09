"""twin.yaml parameter schema (crossover_twin/io/twin_params.py): in step with the nodes, and strict."""

from __future__ import annotations

import ast
import copy
from pathlib import Path

import pytest
import yaml

from crossover_twin.errors import ConfigError
from crossover_twin.io.twin_params import SCHEMA, check_twin_params

ROOT = Path(__file__).resolve().parents[2]
DOC = yaml.safe_load((ROOT / "config" / "twin.yaml").read_text(encoding="utf-8"))


def _calls(node: str, attr: str) -> list[ast.Call]:
    tree = ast.parse((ROOT / "crossover_twin" / "nodes" / f"{node}.py").read_text(encoding="utf-8"))
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "attr", getattr(n.func, "id", None)) == attr]


@pytest.mark.parametrize("node", sorted(SCHEMA))
def test_the_spec_is_the_only_source_of_the_node_declarations(node: str) -> None:
    """Each node declares its parameters from its spec alone (so the launcher's check and the
    node's own cannot disagree): one declare_spec(self, "<node>") and no declare_parameter."""
    spec_calls = _calls(node, "declare_spec")
    assert [c.args[1].value for c in spec_calls if isinstance(c.args[1], ast.Constant)] == [node]
    assert not _calls(node, "declare_parameter")


def test_spec_defaults_are_allowed_values() -> None:
    from crossover_twin.io.twin_params import check_value

    for node, spec in SCHEMA.items():
        for name, p in spec.items():
            check_value(node, name, p.default, p, "spec")


def test_spec_matches_the_code_it_names() -> None:
    from crossover_twin.core.solver.cosim import SITE_DETAILS
    from crossover_twin.nodes.recorder import DEFAULT_PREFIXES

    assert SCHEMA["vehicle_contact"]["equivalent_detail"].choices == SITE_DETAILS
    assert tuple(SCHEMA["recorder"]["prefixes"].default) == DEFAULT_PREFIXES
    assert tuple(SCHEMA["foxglove_bridge"]["prefixes"].default) == DEFAULT_PREFIXES


def test_shipped_twin_yaml_passes() -> None:
    check_twin_params(copy.deepcopy(DOC), "config/twin.yaml")


@pytest.mark.parametrize(
    ("node", "name", "value", "needle"),
    [
        ("/vehicle_contact", "dt_s", 0.0, "dt_s = 0.0"),
        ("/vehicle_contact", "dt_s", 0.2, "≤ 0.001 s"),
        ("/vehicle_contact", "max_iterations", 2.5, "an integer"),
        ("/vehicle_contact", "max_iterations", True, "an integer"),
        ("/bearer_sensors", "range_g", float("nan"), "range_g = nan"),
        ("/calibrator", "auto", "yes", "true or false"),
        ("/track_simulator", "site", "atlantis", "site name"),
        ("/recorder", "prefixes", "/site", "a list of strings"),
        ("/vehicle_contact", "dt", 1e-4, "parameters"),
        # the node's own range (the MEMS emulator needs >= 800 Hz), not a looser one
        ("/track_simulator", "record_interval_s", 2e-3, "≤ 0.00125 s"),
        ("/vehicle_contact", "equivalent_detail", "full", "one of rails, joints, line"),
        ("/calibrator", "max_passages", 5000, "≤ 1000"),
    ],
)
def test_bad_values_are_one_line_errors(node: str, name: str, value: object, needle: str) -> None:
    doc = copy.deepcopy(DOC)
    doc[node]["ros__parameters"][name] = value
    with pytest.raises(ConfigError) as e:
        check_twin_params(doc, "twin.yaml")
    msg = str(e.value)
    assert msg.startswith("twin.yaml: ") and f"{node}.{name}" in msg and needle in msg and "\n" not in msg


def test_unknown_node_block() -> None:
    doc = copy.deepcopy(DOC)
    doc["/track_simulater"] = {"ros__parameters": {"site": "plain"}}
    with pytest.raises(ConfigError, match="/track_simulater"):
        check_twin_params(doc, "twin.yaml")
