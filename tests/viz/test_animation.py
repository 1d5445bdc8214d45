"""Mission animations: frame counts read back from the files, maps recorded on request."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from crsaet.errors import ExportError
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method
from crsaet.sim.recorder import decode_maps, quantise_maps
from crsaet.sim.rundir import RunData, load_run
from crsaet.viz.animation import animate_run, frame_steps, map_peaks


@pytest.fixture(scope="module")
def run(mission_run: Path) -> RunData:
    return load_run(mission_run)


@pytest.mark.parametrize(("steps", "every"), [(34, 1), (34, 5), (47, 10), (40, 40), (3, 7)])
def test_frame_steps(steps: int, every: int) -> None:
    fs = frame_steps(steps, every)
    assert len(fs) == math.ceil(steps / every)
    assert fs[-1] == steps and fs == sorted(set(fs))
    assert all(s % every == 0 for s in fs[:-1])


def test_maps_recorded_every_n_steps_and_at_the_end() -> None:
    sc = resolve("scenario1")
    mission = Mission(sc, get_method("sweep"), 0, max_steps=23)
    assert mission.recorder is not None
    mission.recorder.map_every = 5
    mission.run()
    arrays = mission.recorder.arrays()
    assert arrays["map_steps"].tolist() == [5, 10, 15, 20, 23]
    assert arrays["maps"].shape == (5, sc.n_uavs, sc.grid.n_cells)
    assert arrays["maps"].dtype == np.uint8
    # the last map is the mission's final belief, to the quantisation step
    final = mission.beliefs.prob
    assert np.abs(decode_maps(arrays["maps"][-1]) - final).max() <= 0.5 / 255 + 1e-12
    plain = Mission(sc, get_method("sweep"), 0, max_steps=3)
    plain.run()
    assert plain.recorder is not None and "maps" not in plain.recorder.arrays()


def test_quantisation_round_trip() -> None:
    p = np.linspace(0.0, 1.0, 1001)
    assert np.abs(decode_maps(quantise_maps(p)) - p).max() <= 0.5 / 255 + 1e-12
    assert quantise_maps(np.array([-0.1, 1.2])).tolist() == [0, 255]


def test_map_peaks() -> None:
    img = np.full((50, 50), 0.5)
    img[10, 10] = 0.95
    img[10, 11] = 0.95  # a plateau is one peak
    img[40, 30] = 0.8
    img[41, 30] = 0.7  # a shoulder of the second peak, not a peak
    img[25, 45] = 0.6
    peaks = map_peaks(img, window=5, floor=0.51, limit=10)
    rows_cols = [divmod(int(c), 50) for c in peaks]
    assert rows_cols == [(10, 10), (40, 30), (25, 45)]
    assert len(map_peaks(img, window=5, floor=0.51, limit=2)) == 2
    assert len(map_peaks(img, window=5, floor=0.9, limit=10)) == 1


@pytest.mark.parametrize("every", [1, 4, 100])
def test_gif_frame_count(run: RunData, tmp_path: Path, every: int) -> None:
    out = tmp_path / "m.gif"
    res = animate_run(run, out, every=every, fps=10, dpi=40)
    assert res.frames == math.ceil(run.steps / every)
    assert res.background == "fleet"
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == res.frames
        assert im.info["duration"] == 100
        assert im.size == (256, 256)


def test_background_of_one_uav_and_without_maps(run: RunData, tmp_path: Path) -> None:
    one = animate_run(run, tmp_path / "u.gif", every=10, uav=2, dpi=30)
    assert one.background == "UAV 3"
    bare = RunData(
        run.path,
        run.scenario,
        {k: v for k, v in run.traj.items() if k not in ("maps", "map_steps")},
        run.result,
    )
    res = animate_run(bare, tmp_path / "b.gif", every=10, dpi=30)
    assert res.background == "none" and res.frames == math.ceil(run.steps / 10)
    fleet = animate_run(run, tmp_path / "f.gif", every=10, dpi=30)
    assert fleet.background == "fleet"
    # the three backgrounds differ in their pixels
    pixels = []
    for name in ("u.gif", "b.gif", "f.gif"):
        with Image.open(tmp_path / name) as im:
            im.seek(1)
            pixels.append(np.asarray(im.convert("RGB"), dtype=np.int16))
    for a in range(3):
        for b in range(a + 1, 3):
            assert np.abs(pixels[a] - pixels[b]).mean() > 1.0


def test_mp4(run: RunData, tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")
    import imageio_ffmpeg

    out = tmp_path / "m.mp4"
    res = animate_run(run, out, every=3, fps=8, dpi=40)
    assert out.stat().st_size > 0
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == res.frames == math.ceil(run.steps / 3)
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp"


def test_bad_options(run: RunData, tmp_path: Path) -> None:
    with pytest.raises(ExportError, match=r"\.gif or \.mp4"):
        animate_run(run, tmp_path / "m.avi")
    with pytest.raises(ExportError, match="--every"):
        animate_run(run, tmp_path / "m.gif", every=0)
    with pytest.raises(ExportError, match="--fps"):
        animate_run(run, tmp_path / "m.gif", fps=0.0)
    with pytest.raises(ExportError, match="--uav"):
        animate_run(run, tmp_path / "m.gif", uav=run.n_uavs)


def test_animate_cli(crsaet_cmd: list[str], mission_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "mission.gif"
    r = subprocess.run(
        [
            *crsaet_cmd,
            "animate",
            str(mission_run),
            "--out",
            str(out),
            "--every",
            "8",
            "--dpi",
            "30",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    with Image.open(out) as im:
        assert im.n_frames == math.ceil(load_run(mission_run).steps / 8)
    bad = subprocess.run(
        [*crsaet_cmd, "animate", str(tmp_path / "nothing"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and bad.stderr.startswith("error:")
    assert "Traceback" not in bad.stderr


def test_mp4_without_imageio_ffmpeg_is_a_clear_error(
    run: RunData, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(ExportError, match=r"imageio-ffmpeg.*\.gif"):
        animate_run(run, tmp_path / "m.mp4")
    assert not (tmp_path / "m.mp4").exists()
