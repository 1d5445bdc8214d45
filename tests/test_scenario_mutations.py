"""Mutated built-in scenarios: every file ends in ``ok`` or in error lines, never a traceback.

Each example takes a built-in scenario file, applies one mutation (a deleted key, a swapped
type, a non-finite value, an out-of-range number or an unknown key) and sends it through
``crsaet validate`` (in process, through the same ``main`` as the installed command). A file
that validates must then fly three steps without error.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crsaet.cli import main
from crsaet.config import load_scenario
from crsaet.scenarios import builtin_names, builtin_path
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method

Path_ = tuple[str | int, ...]


def leaves(node: Any, prefix: Path_ = ()) -> list[Path_]:
    """Every key path of a TOML document (tables, arrays and their elements included)."""
    out: list[Path_] = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out += leaves(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out += leaves(v, (*prefix, i))
    return out


def tables(node: Any, prefix: Path_ = ()) -> list[Path_]:
    out: list[Path_] = [prefix] if isinstance(node, dict) else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += tables(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += tables(v, (*prefix, i))
    return out


def parent_of(doc: Any, path: Path_) -> Any:
    node = doc
    for p in path[:-1]:
        node = node[p]
    return node


SWAPS: list[Any] = [True, False, "8.0", "x", [], [1.0], {}, {"a": 1}, 0, 1.5]
NON_FINITE = [math.nan, math.inf, -math.inf]
OUT_OF_RANGE: list[Any] = [-1, 0, -1.0, -1e6, 1e6, 2.0, 1e12]
BUILTIN = builtin_path("scenario1").parent


@st.composite
def mutated(draw: st.DrawFn) -> tuple[str, dict[str, Any], str]:
    name = draw(st.sampled_from(builtin_names()))
    doc = tomllib.loads(builtin_path(name).read_text(encoding="utf-8"))
    # the defaults are mutable too: spell out a few tables the built-ins leave implicit
    doc.setdefault("uav", {"speed": 25.0, "sensor_radius": 800.0, "detection_prob": 0.8})
    doc.setdefault("area", {"size": [6000.0, 6000.0], "cells": [100, 100]})
    doc.setdefault("max_steps", 300)
    kind = draw(st.sampled_from(["delete", "swap", "non-finite", "range", "unknown"]))
    if kind == "unknown":
        where = draw(st.sampled_from(tables(doc)))
        node = doc
        for p in where:
            node = node[p]
        node[draw(st.sampled_from(["speeed", "radius_m", "extra", "headng"]))] = 1.0
        return name, doc, f"unknown key in {where}"
    path = draw(st.sampled_from(leaves(doc)))
    parent = parent_of(doc, path)
    last = path[-1]
    if kind == "delete":
        del parent[last]
    elif kind == "swap":
        parent[last] = draw(st.sampled_from(SWAPS))
    elif kind == "non-finite":
        parent[last] = draw(st.sampled_from(NON_FINITE))
    else:
        parent[last] = draw(st.sampled_from(OUT_OF_RANGE))
    return name, doc, f"{kind} {path}"


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(case=mutated())
def test_a_mutated_scenario_is_ok_or_clear_errors(
    case: tuple[str, dict[str, Any], str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    name, doc, what = case
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main(["validate", str(path)])
    out, err = capsys.readouterr()
    status = exit_.value.code
    assert "Traceback" not in out + err, (what, err)
    if status == 0:
        assert out.startswith("ok: ") and not err, what
        scenario = load_scenario(path)
        result = Mission(scenario, get_method("crs-aet+"), seed=0, max_steps=3).run()
        assert 1 <= result.steps <= 3, what
        assert all(0.0 <= c <= 1.0 for c in result.coverage_curve), what
    else:
        assert status == 2, (what, status, err)
        lines = err.strip().splitlines()
        assert lines, what
        for line in lines:
            # one line per mistake: the file, then its key path, then what is wrong
            assert line.startswith(f"error: {path}: "), (what, line)
            assert len(line.split(": ", 3)) >= 3, (what, line)
