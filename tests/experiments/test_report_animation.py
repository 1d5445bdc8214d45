"""`crsaet report` figures include the focus method's seed-0 mission as a GIF."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from crsaet.experiments.paper import Study
from crsaet.experiments.report import write_report
from crsaet.experiments.runner import run_specs
from crsaet.experiments.store import ResultStore
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method


def test_report_writes_one_animation_per_study(tmp_path: Path) -> None:
    sc = resolve("scenario1").model_copy(update={"max_steps": 9})
    methods = (("sweep", get_method("sweep")), ("greedy", get_method("greedy")))
    study = Study(name="tiny", scenario=sc, methods=methods, baseline="sweep", focus="greedy")
    with ResultStore(tmp_path / "r.sqlite") as store:
        run_specs(study.specs([0]), store, jobs=1)
        path = write_report([study], store, tmp_path / "report", figures=True)
    gif = tmp_path / "report" / "tiny_mission.gif"
    assert gif.is_file()
    assert "![tiny_mission](tiny_mission.gif)" in path.read_text()
    steps = Mission(sc, get_method("greedy"), 0).run().steps
    with Image.open(gif) as im:
        assert im.n_frames == steps  # every step, the last included
