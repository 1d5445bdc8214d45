"""Fingerprints of seeded results, to prove a refactor changes no value: run it on the tree
before and on the tree after, then compare the two files.

``env``: 30 seeded random-action episodes of both environments (scenarios 1, 2 with
discrete actions, 3 with rotated windows, multi-entry, 4 UAVs over 40 x 40 cells, the
belief pipeline of crs-aet+, the guards off), the SHA-256 of every step's observations,
rewards, terminations, truncations and infos and of the final ``mission_result`` (timings
and the method's configuration left out). ``missions``: 102 ``crsaet run`` missions
(scenarios 1-3, prediction and multi-entry with nine presets at seeds 0-1, four generated
scenarios with three), their ``MissionResult.deterministic_dict()``::

    git worktree add /tmp/before <commit>
    PYTHONPATH=/tmp/before/src python benchmarks/fingerprint.py env before-env.json
    python benchmarks/fingerprint.py env after-env.json
    python benchmarks/fingerprint.py compare before-env.json after-env.json

(the same with ``missions``; it runs on two processes, a few minutes).
"""

from __future__ import annotations

import hashlib
import json
import sys
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

ENV_CASES: list[tuple[str, str, dict[str, Any]]] = [
    ("par", "scenario1", {}),
    ("par", "scenario2", {"action": "discrete"}),
    ("par", "scenario3", {"rotate": True}),
    ("par", "multi-entry", {}),
    ("par", "bench44", {}),
    ("par", "scenario1", {"method": "crs-aet+"}),
    ("par", "scenario2", {"safety": False}),
    ("gym", "scenario1", {}),
    ("gym", "scenario2", {"action": "discrete"}),
    ("gym", "bench44", {}),
]
BUILTIN = ["scenario1", "scenario2", "scenario3", "prediction", "multi-entry"]
METHODS = ["crs-aet", "crs-aet+", "gp-baseline", "dhba+", "no-allocation+", "greedy", "sweep"]
METHODS += ["oracle", "crs-aet-learned+"]
GENERATED = [("edge-zones", 0), ("corner-no-intel", 1), ("sides-short-radio", 2), ("cluttered", 3)]
MISSIONS = [("b", s, m, seed) for s in BUILTIN for m in METHODS for seed in (0, 1)]
MISSIONS += [("g", f, m, g) for f, g in GENERATED for m in ("crs-aet+", "oracle", "dhba+")]


def feed(h: Any, x: Any) -> None:
    if isinstance(x, dict):
        for k in sorted(x, key=str):
            h.update(str(k).encode())
            feed(h, x[k])
    elif isinstance(x, list | tuple):
        for v in x:
            feed(h, v)
    elif isinstance(x, np.ndarray):
        h.update(f"{x.dtype}{x.shape}".encode())
        h.update(np.ascontiguousarray(x).tobytes())
    else:
        h.update(repr(x).encode())


def episode(kind: str, name: str, options: dict[str, Any], ep: int) -> str:
    from crsaet.bench import env_scenario
    from crsaet.env import parallel_env
    from crsaet.env.search import SearchEnv

    sc: Any = env_scenario(4, 40, 1) if name == "bench44" else name
    h = hashlib.sha256()
    rng = np.random.default_rng(100 + ep)
    discrete = options.get("action") == "discrete"
    env: Any = parallel_env(sc, **options) if kind == "par" else SearchEnv(sc, **options)
    feed(h, list(env.reset(seed=ep)))
    if kind == "par":
        while env.agents:
            acts = {
                a: int(rng.integers(9)) if discrete else rng.uniform(-0.6, 0.6, 1)
                for a in env.agents
            }
            feed(h, list(env.step(acts)))
    else:
        n, end = env.core.n_uavs, False
        while not end:
            a = rng.integers(9, size=n) if discrete else rng.uniform(-0.6, 0.6, n)
            out = env.step(a)
            feed(h, list(out))
            end = out[2] or out[3]
    d = env.mission_result.deterministic_dict()
    d.pop("method_config", None)
    feed(h, json.dumps(d, sort_keys=True))
    return h.hexdigest()


def mission(job: tuple[str, str, str, int]) -> dict[str, Any]:
    from crsaet.config import load_scenario
    from crsaet.scenarios import builtin_path
    from crsaet.scenarios.generate import generate
    from crsaet.sim.engine import Mission
    from crsaet.sim.methods import get_method

    kind, name, method, seed = job
    sc = load_scenario(builtin_path(name)) if kind == "b" else generate(name, seed)
    d = Mission(sc, get_method(method), seed, record=False).run().deterministic_dict()
    d.pop("method_config", None)
    return {"job": list(job), **d}


def main(argv: list[str]) -> None:
    what = argv[0] if argv else ""
    out: dict[str, Any]
    if what == "env" and len(argv) == 2:
        out = {
            f"{k}:{s}:{json.dumps(o, sort_keys=True)}:{ep}": episode(k, s, o, ep)
            for k, s, o in ENV_CASES
            for ep in range(3)
        }
        Path(argv[1]).write_text(json.dumps(out, indent=1))
        print(f"{len(out)} episodes written to {argv[1]}")
    elif what == "missions" and len(argv) == 2:
        with Pool(2) as pool:
            runs: dict[str, Any] = {
                json.dumps(r.pop("job")): r for r in pool.imap(mission, MISSIONS)
            }
        out = runs
        Path(argv[1]).write_text(json.dumps(out, indent=1, sort_keys=True))
        print(f"{len(out)} missions written to {argv[1]}")
    elif what == "compare" and len(argv) == 3:
        a, b = (json.loads(Path(p).read_text()) for p in argv[1:])
        if not (isinstance(a, dict) and isinstance(b, dict)):
            raise SystemExit("compare needs two files written by this script (JSON objects)")
        for k in sorted(a.keys() ^ b.keys()):
            print(f"only in {argv[1] if k in a else argv[2]}: {k}")
        differ = sorted(k for k in a.keys() & b.keys() if a[k] != b[k])
        for k in differ:
            print("differs:", k)
        print(f"{len(a.keys() & b.keys())} compared, {len(differ)} differ")
        raise SystemExit(1 if differ or a.keys() != b.keys() else 0)
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
