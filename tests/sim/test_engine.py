"""The mission loop: determinism, the belief/truth wall, kinematics, events, metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crsaet.checks import TruthWallBreach, check_determinism, check_truth_wall
from crsaet.config import PriorKind
from crsaet.geometry.angles import wrap
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission, rng_streams
from crsaet.sim.methods import get_method, preset_names

FAST = {"planner": {"pso": {"particles": 8, "iterations": 6}}}


def fast(name: str) -> object:
    m = get_method(name)
    return m.with_overrides(FAST) if m.planner.kind == "dcrto" else m


@pytest.mark.parametrize("method", ["sweep", "greedy", "crs-aet", "dhba"])
def test_same_seed_same_result(method: str) -> None:
    check_determinism(resolve("scenario1"), fast(method), seed=4, max_steps=15)  # type: ignore[arg-type]


def test_different_seeds_differ() -> None:
    a = Mission(resolve("prediction"), get_method("sweep"), 0, record=False, max_steps=30).run()
    b = Mission(resolve("prediction"), get_method("sweep"), 1, record=False, max_steps=30).run()
    assert a.detected_curve != b.detected_curve or a.detection_steps != b.detection_steps


def test_streams_are_independent_children() -> None:
    s = rng_streams(0)
    draws = {k: g.random() for k, g in s.items()}
    assert len(set(draws.values())) == len(draws)
    assert rng_streams(0)["targets"].random() == draws["targets"]


@pytest.mark.parametrize("method", [n for n in preset_names() if n != "oracle"])
def test_no_stage_reads_the_ground_truth(method: str) -> None:
    check_truth_wall(resolve("scenario3"), fast(method), seed=0, max_steps=8)  # type: ignore[arg-type]


def test_the_oracle_is_caught_reading_the_truth() -> None:
    with pytest.raises(TruthWallBreach):
        check_truth_wall(resolve("scenario1"), fast("oracle"), seed=0, max_steps=3)  # type: ignore[arg-type]


@pytest.mark.parametrize("method", ["sweep", "greedy", "crs-aet"])
def test_executed_trajectories_are_fixed_wing_feasible(method: str) -> None:
    sc = resolve("scenario1")
    m = Mission(sc, fast(method), 2, record=True, max_steps=40)  # type: ignore[arg-type]
    m.run()
    assert m.recorder is not None
    tr = m.recorder.arrays()
    paths = tr["uav_paths"]  # (T, n, s, 3)
    act = tr["uav_active"][:-1]
    seg = np.linalg.norm(np.diff(paths[..., :2], axis=2), axis=-1)  # chord lengths
    ds = sc.step_distance / (paths.shape[2] - 1)
    assert np.all(seg[act] <= ds + 1e-6)  # constant speed: arc d per step, chords <= arc
    assert np.all(seg[act] >= 0.98 * ds)
    dh = np.abs(wrap(np.diff(paths[..., 2], axis=2)))
    assert np.all(dh[act] <= ds / sc.uav.min_turn_radius + 1e-6)  # curvature <= 1/R_min
    turn = np.abs(wrap(paths[:, :, -1, 2] - paths[:, :, 0, 2]))
    assert np.all(turn[act] <= sc.uav.max_turn + 1e-9)
    # consecutive steps join up
    np.testing.assert_allclose(paths[1:, :, 0][act[1:]], paths[:-1, :, -1][act[1:]], atol=1e-9)


def test_uav_failure_removes_uav_and_its_maps() -> None:
    sc = resolve("scenario2")
    m = Mission(sc, get_method("sweep"), 0, record=True, max_steps=35)
    res = m.run()
    assert m.recorder is not None
    act = m.recorder.arrays()["uav_active"]
    assert act[30, 3] and not act[31, 3]  # index t holds the state after t steps
    assert act[31:, [0, 1, 2, 4, 5, 6]].all()
    assert not m.world.uav_active[3]
    assert "30" in res.coverage_at and 0 < res.coverage_at["30"] < 1
    assert res.path_length_m[3] == pytest.approx(30 * sc.step_distance)


def test_targets_appear_on_their_step_and_reports_arrive_then() -> None:
    sc = resolve("scenario3")
    m = Mission(sc, get_method("sweep"), 0, record=True, max_steps=20)
    m.run()
    assert m.recorder is not None
    tact = m.recorder.arrays()["target_active"]
    assert not tact[:13, 3].any() and tact[14:, 3].all()
    assert not tact[:, 4].any()  # appears at 28
    assert sorted(r.target for r in m.reports) == [0, 1, 2, 3]
    assert [r.step for r in m.reports if r.target == 3] == [13]


def test_detection_needs_a_confirmed_cell_and_stops_the_target() -> None:
    sc = resolve("prediction")
    m = Mission(sc, get_method("sweep"), 0, record=True)
    res = m.run()
    for j, k in enumerate(res.detection_steps):
        if k is None:
            continue
        assert res.detected_curve[k - 1] >= 1
        assert m.world.targets.speed[j] == 0.0
    if res.found_all:
        assert res.steps_to_all == max(res.detection_steps)  # type: ignore[type-var]
        assert res.steps == res.steps_to_all
    assert all(
        0 <= a <= b <= 1 for a, b in zip(res.coverage_curve, res.coverage_curve[1:], strict=False)
    )


def test_references_stay_out_of_no_fly_zones_over_a_mission() -> None:
    for method in ("sweep", "greedy"):
        res = Mission(resolve("scenario1"), get_method(method), 1, record=False).run()
        assert res.nfz_entries == 0, method
        assert res.min_separation_m is None or res.min_separation_m > 0


def test_sweep_lane_geometry() -> None:
    from crsaet.planning.sweep import lane_centres

    lanes = lane_centres(6000.0, 800.0, 0.1, 3)
    assert np.diff(lanes).max() <= 2 * 800 * 0.9 + 1e-9  # every gap is covered
    assert lanes[0] <= 800 and 6000 - lanes[-1] <= 800


def test_sweep_covers_the_area_in_one_pass() -> None:
    sc = resolve("prediction").model_copy(update={"max_steps": 50})
    res = Mission(sc, get_method("sweep"), 0, record=False).run()
    assert res.coverage_final > 0.97
    assert math.isfinite(res.step_time_ms["median"])


def test_uniform_prior_gives_the_fleet_no_reports() -> None:
    sc = resolve("prediction")
    sc = sc.model_copy(update={"prior": sc.prior.model_copy(update={"kind": PriorKind.UNIFORM})})
    m = Mission(sc, get_method("dg-prediction"), 0, record=False, max_steps=3)
    m.run()
    assert m.reports == []
    assert not m.stages.tracker.tracks.valid.any()


def test_mission_ends_when_every_uav_has_failed() -> None:
    sc = resolve("scenario2")
    sc = sc.model_copy(update={"uavs": [u.model_copy(update={"fails_at": 4}) for u in sc.uavs]})
    res = Mission(sc, get_method("sweep"), 0, record=False).run()
    assert res.steps == 4 and not res.found_all


def test_sweep_keeps_covering_after_a_failure() -> None:
    res = Mission(resolve("scenario2"), get_method("sweep"), 0, record=False, max_steps=90).run()
    assert res.coverage_at["30"] < 0.8
    assert res.coverage_final > 0.99


def test_step_wise_api_drives_the_same_mission_as_run() -> None:
    sc, m = resolve("scenario2"), fast("crs-aet+")
    ref = Mission(sc, m, 3, record=False, max_steps=45).run()  # type: ignore[arg-type]
    mission = Mission(sc, m, 3, record=False, max_steps=45)  # type: ignore[arg-type]
    mission.begin()
    flown = 0
    while (know := mission.start_step()) is not None:
        assert know.step == flown
        decision = mission.decide()
        out = mission.advance(decision.plan.commands, decision)
        flown += 1
        assert out.step == flown - 1 and mission.step == flown
    assert mission.finished
    assert mission.result().deterministic_dict() == ref.deterministic_dict()


def test_step_wise_api_refuses_out_of_order_calls() -> None:
    from crsaet.errors import InvariantError

    mission = Mission(resolve("prediction"), get_method("sweep"), 0, record=False, max_steps=3)
    with pytest.raises(InvariantError):
        mission.decide()
    mission.begin()
    with pytest.raises(InvariantError):
        mission.begin()
    with pytest.raises(InvariantError):
        mission.advance(np.zeros(resolve("prediction").n_uavs))


def test_the_communication_graph_is_the_fresh_one_at_every_step() -> None:
    # the engine reuses the exchange's graph for the next step, without the UAVs failed
    # since: it must equal the graph computed from the poses and the active UAVs
    from crsaet.belief.comms import neighbour_graph

    sc = resolve("scenario2")  # UAV 4 fails at step 30
    m = Mission(sc, get_method("sweep"), seed=1, record=False, max_steps=40)
    m.begin()
    seen_failure = False
    while (know := m.start_step()) is not None:
        w = m.world
        fresh = neighbour_graph(w.uav_poses[:, :2], w.uav_active, sc.uav.comm_radius)
        assert np.array_equal(know.neighbours, fresh)
        seen_failure |= not w.uav_active.all()
        decision = m.decide()
        m.advance(decision.plan.commands, decision)
    assert seen_failure


@pytest.mark.parametrize(
    ("scenario", "method"),
    [("scenario2", "sweep"), ("multi-entry", "greedy"), ("scenario3", "dhba")],
)
def test_a_mission_with_kernels_gives_the_same_result(scenario: str, method: str) -> None:
    sc = resolve(scenario)
    a = Mission(sc, fast(method), seed=2, record=False, max_steps=45, kernels=False).run()  # type: ignore[arg-type]
    b = Mission(sc, fast(method), seed=2, record=False, max_steps=45).run()  # type: ignore[arg-type]
    assert a.deterministic_dict() == b.deterministic_dict()


@pytest.mark.parametrize(
    ("scenario", "method"), [("multi-entry", "crs-aet+"), ("prediction", "crs-aet")]
)
def test_a_mission_split_over_threads_gives_the_same_maps_and_result(
    scenario: str, method: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every batch of maps split over 1 or 3 threads, whatever its size (crsaet.parallel)."""
    from crsaet import parallel

    monkeypatch.setattr(parallel, "MIN_CELLS", 0)
    sc = resolve(scenario)
    got = []
    for threads in (1, 3):
        parallel.set_threads(threads)
        try:
            m = Mission(sc, get_method(method), seed=1, record=False, max_steps=25)
            res = m.run()
        finally:
            parallel.set_threads(None)
        got.append((res.deterministic_dict(), m.beliefs.prob.copy(), m.beliefs.unc.copy()))
    (a, pa, ua), (b, pb, ub) = got
    assert a == b
    assert np.array_equal(pa.view(np.uint64), pb.view(np.uint64))
    assert np.array_equal(ua.view(np.uint64), ub.view(np.uint64))


def test_unread_detections_count_the_targets_found_in_cells_no_uav_read() -> None:
    """A map held high at a target's cell "detects" it without a reading (SPEC §8's rule);
    the metric counts such detections, against the step's own observations."""
    sc = resolve("scenario1")
    m = Mission(sc, get_method("sweep"), 0, record=False)
    m.begin()
    m.start_step()
    m.beliefs.prob[0, :] = 0.95  # UAV 0 believes every cell is confirmed
    out = m.advance(np.zeros(sc.n_uavs))
    read = np.concatenate([o.cells for o in out.observations])
    cells = m.grid.cell_at(m.world.targets.position)
    found = np.flatnonzero(out.newly_detected)
    expected = int(np.sum(~np.isin(cells[found], read)))
    assert found.size == int(m.world.targets.active.sum())  # every active target at once
    assert expected >= 1  # some target is far from every footprint at step 0
    assert m.result().unread_detections == expected


def test_confirm_by_reading_credits_only_a_uav_that_read_the_cell() -> None:
    """With ``uav.confirm_by_reading`` the same phantom map detects only the targets whose
    cell UAV 0 read at that step (its own reading or a received one)."""
    base = resolve("scenario1")
    sc = base.model_copy(update={"uav": base.uav.model_copy(update={"confirm_by_reading": True})})
    assert base.config_hash() != sc.config_hash()
    m = Mission(sc, get_method("sweep"), 0, record=False)
    m.begin()
    m.start_step()
    m.beliefs.prob[0, :] = 0.95
    received: list[object] = []
    deliver = m.exchange.deliver

    def spy(*args: object, **kwargs: object) -> object:
        out = deliver(*args, **kwargs)  # type: ignore[arg-type]
        received.append(out)
        return out

    m.exchange.deliver = spy  # type: ignore[method-assign]
    out = m.advance(np.zeros(sc.n_uavs))
    read0 = np.concatenate([o.cells for o in received[0][0]] or [np.empty(0, np.int64)])  # type: ignore[index]
    cells = m.grid.cell_at(m.world.targets.position)
    active = np.flatnonzero(m.world.targets.active)
    assert np.array_equal(np.flatnonzero(out.newly_detected), active[np.isin(cells[active], read0)])
    assert m.result().unread_detections == 0


def test_confirm_by_reading_off_keeps_the_scenario_hash() -> None:
    """Stored results stay current: the hash scenario1 had before the option existed."""
    sc = resolve("scenario1")
    same = sc.model_copy(update={"uav": sc.uav.model_copy(update={"confirm_by_reading": False})})
    assert same.config_hash() == sc.config_hash() == "f1c5aeaad97d5540"
