"""Recorded trajectories: the SDD and CSV loaders, segment choice, scaling and replay."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from crsaet.config import ReplayConfig, Scenario, scenario_from_dict
from crsaet.errors import ScenarioError
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method
from crsaet.world.recorded import (
    load_csv,
    load_sdd_file,
    load_tracks,
    read_sdd_scales,
    resolve_source,
)
from crsaet.world.replay import choose_segments, scenario_segments
from crsaet.world.world import World


def replay_scenario(replay: dict, **extra: object) -> Scenario:
    data = {
        "max_steps": 30,
        "uavs": [{"position": [100.0, 100.0]}],
        "targets": [
            {"position": [3000.0, 3000.0], "speed": 8.0},
            {"position": [2000.0, 4000.0], "speed": 4.0},
        ],
        "target_model": {"evade": False, "replay": replay},
    }
    data.update(extra)
    return Scenario.model_validate(data)


def test_sdd_file_is_read_in_metres_seconds_with_y_up(sdd_root: Path) -> None:
    f = sdd_root / "scene0" / "video0" / "annotations.txt"
    tracks = load_sdd_file(f, 0.04)
    assert len(tracks) == 6 and tracks[0].name == "scene0/video0#0"
    t0 = tracks[0]
    assert t0.label == "Pedestrian"
    assert np.all(np.diff(t0.t) > 0) and t0.t[0] == 0.0
    # lost frames (every 90th from 45) are dropped
    assert not np.any(np.isclose(t0.t * 30 % 90, 45))
    first = f.read_text().splitlines()[0].split()
    xc = 0.5 * (int(first[1]) + int(first[3])) * 0.04
    yc = -0.5 * (int(first[2]) + int(first[4])) * 0.04
    assert np.allclose(t0.xy[0], [xc, yc])
    assert read_sdd_scales(sdd_root / "estimated_scales.yaml") == {
        ("scene0", "video0"): 0.04,
        ("scene1", "video1"): 0.04,
    }
    everything = load_tracks(sdd_root)
    assert len(everything) == 12


def test_csv_tracks(tmp_path: Path) -> None:
    f = tmp_path / "t.csv"
    f.write_text("t,id,x,y\n2,a,2,0\n0,a,0,0\n1,a,1,1\n0,b,5,5\n1,b,6,5\n")
    a, b = load_csv(f)
    assert a.t.tolist() == [0.0, 1.0, 2.0] and a.xy[1].tolist() == [1.0, 1.0]
    assert b.mean_speed == pytest.approx(1.0)
    g = tmp_path / "noheader.csv"
    g.write_text("0,1,0,0\n1,1,3,4\n")
    assert load_csv(g)[0].mean_speed == pytest.approx(5.0)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("t,id,x,y\n0,1,0\n", "4 columns"),
        ("t,id,x,y\n0,1,zero,0\n", "numbers"),
        ("t,id,x,y\n0,1,nan,0\n", "finite"),
        ("t,id,x,y\n0,1,0,0\n0,1,1,0\n", "same time"),
        ("t,id,x,y\n", "no track"),
    ],
)
def test_bad_csv_is_named(tmp_path: Path, text: str, needle: str) -> None:
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=needle) as e:
        load_csv(f)
    assert "bad.csv" in str(e.value)


def test_bad_sdd_lines_and_sources(tmp_path: Path, sdd_root: Path) -> None:
    f = tmp_path / "annotations.txt"
    f.write_text('0 1 2 3 4 0 0 0 0 "Biker"\nnot an annotation\n')
    with pytest.raises(ScenarioError, match=r"annotations.txt:2: not an SDD annotation line"):
        load_sdd_file(f, 0.04)
    with pytest.raises(ScenarioError, match="no such file"):
        resolve_source(tmp_path / "nothere")
    with pytest.raises(ScenarioError, match="CRSAET_SDD_ROOT"):
        resolve_source("$CRSAET_TEST_UNSET_VARIABLE/x")
    with pytest.raises(ScenarioError, match=r"no <scene>/<video>/annotations\.txt"):
        load_tracks(tmp_path)
    (sdd_root / "estimated_scales.yaml").unlink()
    with pytest.raises(ScenarioError, match="pixel_scale"):
        load_tracks(sdd_root)
    assert len(load_tracks(sdd_root, pixel_scale=0.05)) == 12


def test_segments_are_drawn_by_the_seed_and_scaled(sdd_root: Path) -> None:
    tracks = load_tracks(sdd_root)
    cfg = ReplayConfig(source=str(sdd_root), time_scale=0.05, seed=4)
    a = choose_segments(tracks, 3, cfg, 40, 5.0, [8.0, 8.0, 2.0])
    b = choose_segments(tracks, 3, cfg, 40, 5.0, [8.0, 8.0, 2.0])
    assert [s.track for s in a] == [s.track for s in b]
    assert len({s.track for s in a}) == 3  # no repetition while tracks last
    other = choose_segments(tracks, 3, cfg.model_copy(update={"seed": 5}), 40, 5.0, [8.0] * 3)
    assert [s.track for s in other] != [s.track for s in a]
    shifted = choose_segments(tracks, 2, cfg.model_copy(update={"index": 1}), 40, 5.0, [8.0] * 2)
    assert shifted[0].track == a[1].track
    for seg, v in zip(a, [8.0, 8.0, 2.0], strict=True):
        assert seg.steps == 40
        assert np.mean(np.hypot(*seg.displacements.T)) == pytest.approx(v * 5.0)
    kept = choose_segments(
        tracks, 1, cfg.model_copy(update={"preserve_speed": True}), 40, 5.0, [8.0]
    )
    assert kept[0].scale == 1.0
    # recorded metres: 0.25 recorded s per step at about 1.3 m/s
    assert 0.1 < np.mean(np.hypot(*kept[0].displacements.T)) < 1.0


def test_tracks_too_short_or_too_large(sdd_root: Path) -> None:
    with pytest.raises(ScenarioError, match="time_scale"):
        scenario_segments(replay_scenario({"source": str(sdd_root), "time_scale": 2.0}))
    big = replay_scenario({"source": str(sdd_root), "time_scale": 0.05}, max_steps=400)
    with pytest.raises(ScenarioError, match="larger than the area"):
        scenario_segments(
            big.model_copy(
                update={"targets": [big.targets[0].model_copy(update={"speed": 40.0})] * 2}
            )
        )


def test_world_replays_the_segment_then_walks(sdd_root: Path) -> None:
    sc = replay_scenario({"source": str(sdd_root), "time_scale": 0.05, "seed": 1})
    w = World(sc)
    assert w.replay is not None
    w.targets.active[:] = True
    start = w.targets.position.copy()
    rng = np.random.default_rng(0)
    positions = [start]
    for _ in range(30):
        w.move_targets(rng)
        positions.append(w.targets.position.copy())
    path = np.asarray(positions)
    for j in range(2):
        seg = w.replay[j]
        n = min(seg.steps, 30)
        expect = start[j] + np.cumsum(seg.displacements[:n], axis=0)
        assert np.allclose(path[1 : n + 1, j], expect)
    # a detected target stops
    w.mark_detected(np.array([True, False]))
    before = w.targets.position.copy()
    w.move_targets(rng)
    assert np.array_equal(w.targets.position[0], before[0])


def test_evasion_is_layered_on_the_replay(sdd_root: Path) -> None:
    sc = replay_scenario(
        {"source": str(sdd_root), "time_scale": 0.05},
        uavs=[{"position": [3300.0, 3000.0]}],
        target_model={"evade": True, "replay": {"source": str(sdd_root), "time_scale": 0.05}},
    )
    w = World(sc)
    w.targets.active[:] = True
    w.move_targets(np.random.default_rng(0))
    # target 0 is 300 m from the UAV (R_t = 900 m): it flees along -x, 40 m
    assert np.allclose(w.targets.position[0], [2960.0, 3000.0])


def test_missions_run_on_replayed_targets(sdd_root: Path) -> None:
    base = resolve("scenario1")
    data = base.model_dump(mode="json")
    data["target_model"]["replay"] = {"source": str(sdd_root), "time_scale": 0.05, "seed": 2}
    sc = Scenario.model_validate(data)
    a = Mission(sc, get_method("crs-aet+"), 0, max_steps=25, record=False).run()
    b = Mission(sc, get_method("crs-aet+"), 0, max_steps=25, record=False).run()
    plain = Mission(base, get_method("crs-aet+"), 0, max_steps=25, record=False).run()
    da, db = a.to_dict(), b.to_dict()
    for d in (da, db):
        d.pop("step_time_ms")
    assert da == db
    assert a.config_hash != plain.config_hash
    assert a.coverage_curve != plain.coverage_curve  # the targets moved otherwise


def test_replay_config_keys_are_checked() -> None:
    with pytest.raises(ScenarioError):
        scenario_from_dict(
            {
                "uavs": [{"position": [1, 1]}],
                "targets": [{"position": [5, 5]}],
                "target_model": {"replay": {"source": "x", "speeed": 3}},
            }
        )
    assert math.isclose(ReplayConfig(source="x").time_scale, 1.0)
