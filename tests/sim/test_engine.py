"""The mission loop: determinism, the belief/truth wall, kinematics, events, metrics."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from crsaet.checks import TruthWallBreach, check_determinism, check_truth_wall
from crsaet.config import PriorKind
from crsaet.env.safety import layer_stream
from crsaet.geometry.angles import wrap
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method, preset_names
from crsaet.sim.streams import STREAMS, rng_streams
from crsaet.world.sensor import Observation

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


@pytest.mark.parametrize("seed", [0, 7, 2**31 - 1, 2**64 + 3])
def test_streams_are_built_when_read_and_are_the_spawned_children(seed: int) -> None:
    s = rng_streams(seed)
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    assert list(s) == list(STREAMS) and s._made == {}
    # read out of order: each is its own child's stream, whenever it is built
    for name in ("planner", "targets", "comms"):
        want = np.random.default_rng(children[STREAMS.index(name)])
        assert s[name].bit_generator.state == want.bit_generator.state
        assert np.array_equal(s[name].random(3), want.random(3))
    assert set(s._made) == {"planner", "targets", "comms"}
    assert s["targets"] is s["targets"]  # one generator per stream, its draws go on
    for name in ("sensing", "intel"):
        want = np.random.default_rng(children[STREAMS.index(name)])
        assert s[name].bit_generator.state == want.bit_generator.state
    # the env's safety layer takes the child after them
    after = np.random.SeedSequence(seed).spawn(len(STREAMS) + 1)[-1]
    assert (
        layer_stream(seed).bit_generator.state == np.random.default_rng(after).bit_generator.state
    )
    with pytest.raises(KeyError):
        s["weather"]
    with pytest.raises(ValueError, match="non-negative"):
        rng_streams(-1)
    with pytest.raises(TypeError):
        rng_streams(1.5)  # type: ignore[arg-type]
    if seed < 2**63:  # numpy's integers are seeds as the same Python int
        same = rng_streams(np.int64(seed))  # type: ignore[arg-type]
        assert same["intel"].bit_generator.state == s["intel"].bit_generator.state


def test_a_mission_that_does_not_decide_builds_its_stages_only_when_read() -> None:
    sc = resolve("scenario2")
    sweep = Mission(sc, get_method("sweep"), 0, max_steps=4, decides=False)
    sweep.begin()
    while sweep.start_step() is not None:
        sweep.advance(np.zeros(sc.n_uavs))
    assert sweep._stages is None  # the sweep neither tracks nor predicts
    assert sweep.stages.planner is sweep.stages.planner  # built once, when read
    predicting = Mission(sc, get_method("crs-aet+"), 0, max_steps=4, decides=False)
    assert predicting._stages is None
    predicting.begin()
    predicting.start_step()
    assert predicting._stages is not None  # its prediction read them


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


def _phantom_step(
    confirm_by_reading: bool,
    latency: int = 0,
    detection_prob: float = 0.999,
    maps: Any = None,
    seed: int = 0,
) -> tuple[Mission, Any, list[list[Observation]]]:
    """Scenario 1 with target 0 parked under UAV 0 and a near-perfect sensor (p_d 0.999), UAV
    0's map set to 0.99 everywhere, one step flown; returns the mission, the step's outcome and
    what each UAV received. Every active target is then above delta_p in UAV 0's map (a miss
    leaves 0.96), but only target 0's cell is surely read. ``maps(mission)`` may set the maps
    instead."""
    base = resolve("scenario1")
    targets = list(base.targets)
    targets[0] = targets[0].model_copy(update={"position": base.uavs[0].position, "speed": 0.0})
    uav = base.uav.model_copy(
        update={"confirm_by_reading": confirm_by_reading, "detection_prob": detection_prob}
    )
    comms = base.comms.model_copy(update={"latency": latency})
    sc = base.model_copy(update={"targets": targets, "uav": uav, "comms": comms})
    m = Mission(sc, get_method("sweep"), seed, record=False)
    m.begin()
    m.start_step()
    m.beliefs.prob[0, :] = 0.99
    if maps is not None:
        maps(m)
    received: list[list[Observation]] = []
    route = m.exchange.route  # what deliver routes over its matrix, and the engine's own

    def spy(*args: Any, **kwargs: Any) -> list[list[Observation]]:
        out = route(*args, **kwargs)
        received.extend(out)
        return out

    m.exchange.route = spy  # type: ignore[method-assign]
    return m, m.advance(np.zeros(sc.n_uavs)), received


def test_unread_detections_count_the_targets_found_in_cells_no_uav_read() -> None:
    """SPEC §8's rule detects every target in UAV 0's phantom map; the metric counts those
    whose cell no observation of the step read (target 0's was read)."""
    m, out, _ = _phantom_step(confirm_by_reading=False)
    read = np.concatenate([o.cells for o in out.observations])
    cells = m.grid.cell_at(m.world.targets.position)
    found = np.flatnonzero(out.newly_detected)
    assert np.array_equal(found, np.flatnonzero(m.world.targets.active))
    assert np.isin(cells[0], read) and 0 in found
    expected = int(np.sum(~np.isin(cells[found], read)))
    assert 1 <= expected < found.size
    assert m.result().unread_detections == expected


def test_confirm_by_reading_credits_only_a_uav_that_read_the_cell() -> None:
    """The same step with ``uav.confirm_by_reading``: a target is detected when some UAV whose
    map holds p >= delta_p in its cell applied a positive reading of that cell of this step."""
    m, out, received = _phantom_step(confirm_by_reading=True)
    cells = m.grid.cell_at(m.world.targets.position)
    threshold = m.scenario.uav.confirm_threshold
    expected = [
        j
        for j in np.flatnonzero(m.world.targets.active)
        if any(
            m.beliefs.prob[i, cells[j]] >= threshold
            and any(o.step == 0 and o.readings[o.cells == cells[j]].any() for o in received[i])
            for i in np.flatnonzero(m.world.uav_active)
        )
    ]
    assert 0 in expected and len(expected) < int(m.world.targets.active.sum())
    assert np.flatnonzero(out.newly_detected).tolist() == expected
    assert m.result().unread_detections == 0


def test_confirm_by_reading_needs_a_positive_reading() -> None:
    """A miss in a cell held at 0.99 leaves 0.96 >= delta_p: no confirmation on it."""
    m, out, received = _phantom_step(confirm_by_reading=True, detection_prob=0.25, seed=1)
    c0 = int(m.grid.cell_at(m.world.targets.position[:1])[0])
    mine = [o.readings[o.cells == c0] for o in received[0] if o.step == 0]
    assert np.concatenate(mine).size and not np.concatenate(mine).any()  # read, a miss
    assert m.beliefs.prob[0, c0] >= m.scenario.uav.confirm_threshold
    assert not out.newly_detected[0]


def test_confirm_by_reading_needs_the_reader_to_hold_the_cell() -> None:
    """UAV 0 reads target 0's cell (a hit) but holds it low; a far UAV holds it high but did
    not read it: no detection, though SPEC §8's rule alone would give one."""
    far: list[int] = []

    def maps(m: Mission) -> None:
        xy = m.world.uav_poses[:, :2]
        k = int(np.argmax(np.hypot(*(xy - xy[0]).T)))
        c0 = int(m.grid.cell_at(m.world.targets.position[:1])[0])
        m.beliefs.prob[:, c0] = 0.01
        m.beliefs.prob[k, c0] = 0.99
        far.append(k)

    m, out, received = _phantom_step(confirm_by_reading=True, maps=maps)
    c0 = int(m.grid.cell_at(m.world.targets.position[:1])[0])
    assert any(o.readings[o.cells == c0].any() for o in received[0])  # UAV 0: a hit
    assert not any(np.isin(c0, o.cells) for o in received[far[0]])  # the far UAV: no reading
    assert m.beliefs.prob[far[0], c0] >= m.scenario.uav.confirm_threshold > m.beliefs.prob[0, c0]
    assert not out.newly_detected[0]


def test_confirm_by_reading_ignores_a_delayed_reading() -> None:
    """With ``comms.latency`` a reading arrives steps after it was taken: it is applied, but a
    target is not confirmed on it (it may have walked in since)."""
    m, out, received = _phantom_step(confirm_by_reading=True, latency=2)
    assert out.newly_detected[0]  # UAV 0 read target 0's cell itself, at this step
    m.start_step()
    m.advance(np.zeros(m.scenario.n_uavs))  # step 1
    m.start_step()
    t = m.world.targets
    j = int(np.flatnonzero(t.active & ~m.world.detected & (t.speed > 0))[0])
    t.speed[j] = 0.0  # stays in its cell
    c = int(m.grid.cell_at(t.position[j : j + 1])[0])
    m.beliefs.prob[1, c] = 0.99
    late = Observation(2, 0, np.array([c]), np.array([True]))  # UAV 2's reading of step 0
    m.exchange._pending.appendleft((2, 1, late))  # arriving at UAV 1 now (step 2)
    before = m.step
    step = m.advance(np.zeros(m.scenario.n_uavs))
    assert before == 2 and late in received[-m.scenario.n_uavs + 1]
    read = np.concatenate([o.cells for o in step.observations])
    assert not np.isin(c, read)  # nobody read it at step 2
    assert not step.newly_detected[j]


def test_confirm_by_reading_off_keeps_the_scenario_hash() -> None:
    """Stored results stay current: the hash scenario1 had before the option existed."""
    sc = resolve("scenario1")
    same = sc.model_copy(update={"uav": sc.uav.model_copy(update={"confirm_by_reading": False})})
    assert same.config_hash() == sc.config_hash() == "f1c5aeaad97d5540"


def test_first_read_steps_are_each_targets_first_footprint_entry() -> None:
    """The metric against a count of its own: after every step, an active target whose cell
    centre lies within R_s of an active UAV has been read (SPEC §1's footprint). Scenario 3
    has targets appearing at steps 13, 28 and 52: before that they are not read."""
    sc = resolve("scenario3")
    m = Mission(sc, get_method("sweep"), 4, record=False, max_steps=90)
    m.begin()
    expected: list[int | None] = [None] * sc.n_targets
    while m.start_step() is not None:
        decision = m.decide()
        m.advance(decision.plan.commands, decision)
        w = m.world
        uavs = w.uav_poses[w.uav_active, :2]
        centres = m.grid.center(m.grid.cell_at(w.targets.position))
        dist = np.hypot(*(centres[:, None, :] - uavs[None, :, :]).transpose(2, 0, 1))
        for j in np.flatnonzero(w.targets.active & (dist <= sc.uav.sensor_radius).any(axis=1)):
            if expected[j] is None:
                expected[j] = m.step
    got = m.result().first_read_steps
    assert got == expected
    assert sum(s is not None for s in got) >= 5 and len(set(got)) >= 4
    late = [t.appears_at for t in sc.targets]
    assert any(s is not None and a > 0 and s > a for s, a in zip(got, late, strict=True))


def test_first_read_steps_count_readings_not_detections() -> None:
    """A target detected in a cell nobody read (SPEC §8 credits a map at 0.99 there) has no
    first reading until a footprint reaches it later, after its detection."""
    base = resolve("scenario1")
    uavs = np.array([u.position for u in base.uavs])
    gap = np.array([float(np.min(np.hypot(*(uavs - t.position).T))) for t in base.targets])
    beyond = gap > base.uav.sensor_radius + 300.0  # not read at step 1
    beyond[0] = False  # _phantom_step parks target 0 under UAV 0
    j = int(np.flatnonzero(beyond)[np.argmin(gap[beyond])])  # the nearest of those

    def phantom_at_target(m: Mission) -> None:
        m.beliefs.prob[0, :] = m.beliefs.prob[1, :]
        m.beliefs.prob[0, m.grid.cell_at(m.world.targets.position[j])] = 0.99

    m, out, _ = _phantom_step(confirm_by_reading=False, maps=phantom_at_target)
    assert out.newly_detected[j]  # (target 0, parked under UAV 0, may be found by its reading)
    assert m.first_read_steps[j] is None and m.first_read_steps[0] == 1
    while m.start_step() is not None and m.step < 250:
        decision = m.decide()
        m.advance(decision.plan.commands, decision)
    read = m.result().first_read_steps[j]
    assert read is not None and read > m.result().detection_steps[j] == 1  # type: ignore[operator]
