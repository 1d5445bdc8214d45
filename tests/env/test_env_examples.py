"""The env examples users copy run as documented (docs/env.md, "Examples"), each in a
process of its own. The PPO example needs the optional stable-baselines3 and trains for
minutes, so it is not run here."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_the_random_rollout_finds_the_targets_it_reports(tmp_path: Path) -> None:
    out = run_example("env_random_rollout.py", cwd=tmp_path)
    m = re.search(r"found (\d+)/(\d+) targets, detection steps \[([^\]]*)\]", out)
    assert m is not None, out
    found, total = int(m.group(1)), int(m.group(2))
    steps = [s.strip() for s in m.group(3).split(",")]
    assert total == len(steps) and found == sum(s != "None" for s in steps)


@pytest.mark.parametrize("mode", [[], ["--async"]])
def test_the_vector_env_example_steps_every_env(mode: list[str], tmp_path: Path) -> None:
    out = run_example("env_vector.py", "2", "20", *mode, cwd=tmp_path)
    assert "2 envs x 20 steps" in out and "belief windows (2, 7, 2, 21, 21)" in out


def test_the_method_policy_example_writes_one_frame_per_step(tmp_path: Path) -> None:
    gif = tmp_path / "sweep.gif"
    out = run_example("env_method_gif.py", "sweep", "scenario2", "0", str(gif), cwd=tmp_path)
    m = re.search(r"steps to all (\d+), .*; (\d+) frames", out)
    assert m is not None, out
    steps, frames = int(m.group(1)), int(m.group(2))
    assert frames == steps + 1  # the start, then every step
    with Image.open(gif) as im:
        assert getattr(im, "n_frames", 1) == frames  # an animated GIF's frame count
