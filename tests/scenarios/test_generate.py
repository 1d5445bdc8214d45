"""Scenario families: valid, deterministic, spanning what the benchmark suite needs."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
from pathlib import Path

import pytest

from crsaet.config import PriorKind, dump_scenario, load_scenario
from crsaet.errors import ScenarioError
from crsaet.scenarios.generate import (
    FAMILIES,
    Entry,
    check_generated,
    family_names,
    generate,
    scale_scenario,
)

SEEDS = range(8)


@pytest.mark.parametrize("name", list(FAMILIES))
def test_every_draw_is_valid_and_inside_its_family_ranges(name: str) -> None:
    fam = FAMILIES[name]
    for seed in SEEDS:
        s = generate(name, seed)
        assert check_generated(s) == []
        lx, ly = s.area.size
        assert lx == ly and fam.area[0] <= lx <= fam.area[1] + 60.0
        assert fam.n_uavs[0] <= s.n_uavs <= fam.n_uavs[1]
        assert fam.n_targets[0] <= s.n_targets <= fam.n_targets[1]
        assert fam.zones[0] <= len(s.no_fly_zones) <= fam.zones[1]
        assert s.prior.kind is fam.prior
        assert fam.comm_radius[0] <= s.uav.comm_radius <= fam.comm_radius[1]
        fails = [u.fails_at for u in s.uavs if u.fails_at is not None]
        assert fam.failures[0] <= len(fails) <= fam.failures[1]
        assert all(f < s.max_steps for f in fails)
        assert all(0.0 <= t.speed <= 15.0 for t in s.targets)
        # starts well apart and clear of every zone's cost radius
        pts = [u.position for u in s.uavs]
        gaps = [math.dist(a, b) for i, a in enumerate(pts) for b in pts[i + 1 :]]
        assert not gaps or min(gaps) >= 2 * s.uav.safe_distance
        for z in s.no_fly_zones:
            assert all(math.dist(p, z.center) > z.cost_radius for p in pts)
            assert all(math.dist(t.position, z.center) > z.cost_radius for t in s.targets)


@pytest.mark.parametrize("name", family_names())
def test_same_family_and_seed_give_the_same_file(name: str, tmp_path: Path) -> None:
    a, b = generate(name, 5), generate(name, 5)
    assert dump_scenario(a) == dump_scenario(b)
    assert dump_scenario(generate(name, 6)) != dump_scenario(a)
    path = tmp_path / "s.toml"
    path.write_text(dump_scenario(a))
    assert load_scenario(path).config_hash() == a.config_hash()


def test_the_families_span_the_field() -> None:
    draws = [generate(n, s) for n in FAMILIES for s in SEEDS]
    sizes = [d.area.size[0] for d in draws]
    assert min(sizes) <= 5100.0 and max(sizes) >= 14000.0
    assert min(d.n_uavs for d in draws) == 4 and max(d.n_uavs for d in draws) >= 28
    assert min(d.n_targets for d in draws) <= 4 and max(d.n_targets for d in draws) >= 19
    assert any(d.n_uavs < d.n_targets for d in draws)
    assert {f.entry for f in FAMILIES.values()} == set(Entry)
    assert max(len(d.no_fly_zones) for d in draws) == 6
    assert min(len(d.no_fly_zones) for d in draws) == 0
    late = [d for d in draws if any(t.appears_at > 0 for t in d.targets)]
    assert {d.prior.kind for d in late} == {PriorKind.REPORTS, PriorKind.UNIFORM}
    assert any(d.prior.kind is PriorKind.UNIFORM for d in draws)
    assert any(d.uav.comm_radius <= 1000.0 for d in draws)
    assert any(u.fails_at is not None for d in draws for u in d.uavs)
    speeds = [t.speed for d in draws for t in d.targets]
    assert 0.0 in speeds and max(speeds) >= 14.0
    assert min(s for s in speeds if s > 0) <= 3.5
    mixed = [d for d in draws if {t.speed == 0 for t in d.targets} == {True, False}]
    assert mixed and any(max(t.speed for t in d.targets) >= 12.0 for d in mixed)


def test_launch_point_and_corner_starts_are_clustered() -> None:
    for name in ("launch-point", "corner-no-intel"):
        s = generate(name, 1)
        xs = [u.position[0] for u in s.uavs]
        ys = [u.position[1] for u in s.uavs]
        # within half the area: the launch circle is as small as separated start circles
        # allow (chords of LAUNCH_SPACING), the corner lattice CORNER_SPACING apart
        half = 0.5 * s.area.size[0]
        assert max(xs) - min(xs) < half and max(ys) - min(ys) < half


def test_sides_entries_use_the_family_number_of_borders() -> None:
    for name, allowed in (
        ("sides-short-radio", {4}),
        ("cluttered", {2, 3}),
        ("wide-area", {2, 3, 4}),
    ):
        for seed in SEEDS:
            headings = {round(u.heading, 3) for u in generate(name, seed).uavs}
            assert len(headings) in allowed


def test_scale_layout_has_the_shape_of_the_scale_benchmarks() -> None:
    s = scale_scenario(20, 300)
    assert s.area.size == (18000.0, 18000.0) and s.area.cells == (300, 300)
    assert s.n_uavs == 20 and s.n_targets == 12
    assert all(u.position[1] == 100.0 and u.heading == math.pi / 2 for u in s.uavs)
    xs = [u.position[0] for u in s.uavs]
    steps = [b - a for a, b in itertools.pairwise(xs)]
    assert max(steps) - min(steps) <= 0.2 and xs[0] == pytest.approx(18000 - xs[-1], abs=0.2)
    assert all(t.speed == 8.0 and t.appears_at == 0 for t in s.targets)
    assert scale_scenario(50, 1000).n_targets == 30
    with pytest.raises(ScenarioError):
        scale_scenario(200, 10)


def test_unknown_family_and_negative_seed_are_user_errors() -> None:
    with pytest.raises(ScenarioError, match="generate --list"):
        generate("nope", 0)
    with pytest.raises(ScenarioError):
        generate("edge-zones", -1)


def _crsaet(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crsaet.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_cli_lists_families_and_writes_a_valid_file(tmp_path: Path) -> None:
    r = _crsaet("generate", "--list")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert [line.split("\t")[0] for line in lines] == family_names()
    assert all(len(line.split("\t")[1]) > 20 for line in lines)
    out = tmp_path / "g.toml"
    r = _crsaet("generate", "cluttered", "--seed", "3", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert load_scenario(out).config_hash() == generate("cluttered", 3).config_hash()
    r = _crsaet("validate", str(out))
    assert r.returncode == 0 and r.stdout.startswith("ok")
    r = _crsaet("generate", "nope")
    assert r.returncode == 2 and "error:" in r.stderr
