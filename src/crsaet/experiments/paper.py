"""The paper's studies (SPEC §9) as lists of runs, plus the references beside them.

Every study names its scenario(s), its labelled methods and, for the report, its baseline
(the row the "change" column compares against) and the paper's published numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from crsaet.config import DEFAULT_METHOD, MethodConfig, Scenario
from crsaet.errors import CrsAetError
from crsaet.experiments.runner import RunSpec, expand
from crsaet.scenarios import resolve
from crsaet.sim.methods import get_method

REFERENCES = ("sweep", "oracle")
PLUS_PREDICTION = ("gp-baseline+", "dg-prediction+", "imraa-gaussian+", "crs-aet+")
PLUS_SCENARIO = ("no-allocation+", "dhba+", "imraa+")
"""The peak-hold variants (beyond the paper), reported beside the paper's presets."""
BEYOND = (*PLUS_PREDICTION, DEFAULT_METHOD)
"""The prediction study's methods beyond the paper: the peak-hold variants and the default."""
BEYOND_SCENARIO = (*PLUS_SCENARIO, DEFAULT_METHOD)
"""The same in the scenario studies (``imraa+`` is ``crs-aet+`` there)."""
DRAWN_SEED = 0
"""The seed whose missions a report draws (trajectory panels, maps, animation)."""
MAX_PANELS = 12
"""Studies with more methods than this get no trajectory panels (none are recorded)."""


@dataclass(frozen=True)
class PaperRow:
    """A published row: steps, coverage [%], seconds per step (and coverage at failure)."""

    steps: float
    coverage: float
    seconds: float
    coverage_at_failure: float | None = None


@dataclass(frozen=True)
class Study:
    """One experiment: a scenario, labelled methods, a baseline and the paper's numbers."""

    name: str
    scenario: Scenario
    methods: tuple[tuple[str, MethodConfig], ...]
    baseline: str
    focus: str
    """The method whose advantage the study measures (e.g. ``crs-aet``)."""
    paper: dict[str, PaperRow] = field(default_factory=dict)
    title: str = ""

    def specs(self, seeds: Sequence[int]) -> list[RunSpec]:
        """Every run; those the report draws (seed :data:`DRAWN_SEED` of every method, the
        focus with its maps each step) store their recorded arrays."""
        specs = expand(self.name, self.scenario, self.methods, seeds)
        if len(self.methods) > MAX_PANELS:
            return specs
        return [
            replace(s, record=True, map_every=1 if s.label == self.focus else 0)
            if s.seed == DRAWN_SEED
            else s
            for s in specs
        ]


def _presets(names: Sequence[str]) -> tuple[tuple[str, MethodConfig], ...]:
    return tuple((n, get_method(n)) for n in names)


def _variants(
    base: str, key: str, values: Sequence[object], label: str
) -> tuple[tuple[str, MethodConfig], ...]:
    section, param = key.split(".")
    return tuple((f"{label}={v}", get_method(base, {section: {param: v}})) for v in values)


def main_studies() -> dict[str, Study]:
    """The four studies of Tables 3, 5, 6 and 8, each with the sweep and oracle references."""
    s1_paper = {
        "no-allocation": PaperRow(80, 76.05, 11.26),
        "dhba": PaperRow(67, 52.42, 11.01),
        "imraa": PaperRow(47, 60.28, 11.03),
    }
    return {
        "prediction": Study(
            "prediction",
            resolve("prediction"),
            _presets(
                [
                    "gp-baseline",
                    "dg-prediction",
                    "imraa-gaussian",
                    "crs-aet",
                    *BEYOND,
                    *REFERENCES,
                ]
            ),
            baseline="gp-baseline",
            focus="crs-aet",
            title="Prediction study (Table 3)",
            paper={
                "gp-baseline": PaperRow(77, 83.97, 9.37),
                "dg-prediction": PaperRow(75, 69.61, 9.17),
                "imraa-gaussian": PaperRow(51, 61.89, 9.40),
                "crs-aet": PaperRow(48, 57.19, 9.09),
            },
        ),
        "scenario1": Study(
            "scenario1",
            resolve("scenario1"),
            _presets(["no-allocation", "dhba", "imraa", *BEYOND_SCENARIO, *REFERENCES]),
            baseline="no-allocation",
            focus="imraa",
            title="Scenario 1 (Table 5)",
            paper=s1_paper,
        ),
        "scenario2": Study(
            "scenario2",
            resolve("scenario2"),
            _presets(["no-allocation", "dhba", "imraa", *BEYOND_SCENARIO, *REFERENCES]),
            baseline="no-allocation",
            focus="imraa",
            title="Scenario 2: UAV 4 fails at step 30 (Table 6)",
            paper={
                "no-allocation": PaperRow(71, 72.11, 11.11, 37.61),
                "dhba": PaperRow(69, 51.33, 11.25, 33.39),
                "imraa": PaperRow(53, 61.75, 11.20, 42.81),
            },
        ),
        "scenario3": Study(
            "scenario3",
            resolve("scenario3"),
            _presets(["no-allocation", "dhba", "imraa", *BEYOND_SCENARIO, *REFERENCES]),
            baseline="no-allocation",
            focus="imraa",
            title="Scenario 3: targets appearing mid-mission (Table 8)",
            paper={
                "no-allocation": PaperRow(114, 87.92, 12.25),
                "dhba": PaperRow(72, 57.69, 12.32),
                "imraa": PaperRow(54, 57.97, 12.89),
            },
        ),
    }


def extra_studies() -> dict[str, Study]:
    """Sensitivity and ablation studies beyond the main tables."""
    gammas = [0.02, 0.05, 0.10, 0.15, 0.20]
    grid = [round(0.1 * i, 1) for i in range(6)]
    propagation = tuple(
        (f"mu={mu},nu={nu}", get_method("crs-aet+", {"allocation": {"mu": mu, "nu": nu}}))
        for mu in grid
        for nu in grid
    )
    return {
        "gamma": Study(
            "gamma",
            resolve("prediction"),
            _variants("crs-aet", "prediction.gamma", gammas, "gamma"),
            baseline="gamma=0.1",
            focus="gamma=0.1",
            title="Diffusion coefficient gamma (Table 11)",
        ),
        "propagation": Study(
            "propagation",
            resolve("scenario1"),
            propagation,
            baseline="mu=0.0,nu=0.0",
            focus="mu=0.2,nu=0.1",
            title="Utility propagation mu, nu on crs-aet+ (Fig. 16)",
        ),
        "connectivity": Study(
            "connectivity",
            resolve("scenario1"),
            _variants("crs-aet", "prediction.connectivity", [4, 8], "connectivity"),
            baseline="connectivity=4",
            focus="connectivity=8",
            title="Grid-graph connectivity (Table 9)",
        ),
        "multi-entry": Study(
            "multi-entry",
            resolve("multi-entry"),
            _presets(["no-allocation", "dhba", "imraa", *BEYOND_SCENARIO, *REFERENCES]),
            baseline="no-allocation",
            focus="imraa",
            title="Multi-entry layout (Supplementary Table S2)",
        ),
    }


SEPARATION_SCENARIOS = ("prediction", "scenario1", "scenario2", "scenario3", "multi-entry")
SEPARATION_PLUS = {
    "prediction": (DEFAULT_METHOD, "crs-aet+", "sweep", "greedy"),
    "scenario1": (DEFAULT_METHOD, "imraa+", "sweep", "greedy"),
    "scenario2": (DEFAULT_METHOD, "imraa+", "sweep", "greedy"),
    "scenario3": (DEFAULT_METHOD, "imraa+", "sweep", "greedy"),
    "multi-entry": (DEFAULT_METHOD, "imraa+", "sweep", "greedy"),
}
SEPARATION_PAPER = {
    "prediction": ("crs-aet",),
    "scenario1": ("imraa",),
    "scenario2": ("imraa",),
    "scenario3": ("imraa",),
    "multi-entry": ("imraa",),
}
SEPARATION_BASELINES = {
    "prediction": (
        "gp-baseline+",
        "dg-prediction+",
        "imraa-gaussian+",
        "gp-baseline",
        "dg-prediction",
        "imraa-gaussian",
        "oracle",
    ),
    "scenario1": ("no-allocation+", "dhba+", "no-allocation", "dhba", "oracle"),
    "scenario2": ("no-allocation+", "dhba+", "no-allocation", "dhba", "oracle"),
    "scenario3": ("no-allocation+", "dhba+", "no-allocation", "dhba", "oracle"),
    "multi-entry": (),
}
"""Methods compared with the separation guarantee on and off, per scenario: the default
family and the references (PLUS), the paper's focus presets (PAPER) and the remaining
methods of the four main studies (BASELINES)."""


SEPARATION_SENSITIVITY = ("gamma", "connectivity", "propagation")
"""The sensitivity studies whose every variant is also run guarded against unguarded."""


def _guarded_pair(
    name: str, scenario: Scenario, label: str, method: MethodConfig, on: str
) -> Study:
    """``method`` with the separation guarantee (focus) against itself without (baseline),
    so the report's paired difference is the guarantee's cost in steps."""
    off = f"{label} unguarded"
    unguarded = method.with_overrides({"planner": {"safety": {"separation_guard": False}}})
    return Study(
        name,
        scenario,
        ((off, unguarded), (label, method)),
        baseline=off,
        focus=label,
        title=f"Separation guarantee: {label} on {on}",
    )


def separation_study(scenario: str, method: str) -> Study:
    """A preset on a scenario with the separation guarantee against itself without."""
    return _guarded_pair(
        f"separation-{scenario}-{method}", resolve(scenario), method, get_method(method), scenario
    )


def separation_sensitivity_studies() -> dict[str, Study]:
    """Every variant of the sensitivity studies (gamma, connectivity, propagation) with the
    guarantee against itself without, named ``separation-<study>-<variant>``."""
    extra = extra_studies()
    out = {}
    for study in SEPARATION_SENSITIVITY:
        base = extra[study]
        for label, method in base.methods:
            name = f"separation-{study}-{label}"
            out[name] = _guarded_pair(name, base.scenario, label, method, study)
    return out


def separation_studies() -> dict[str, Study]:
    """The guarantee on against off, for the + presets, the references and the paper's,
    and for every variant of the sensitivity studies."""
    out = {}
    for table in (SEPARATION_PLUS, SEPARATION_PAPER, SEPARATION_BASELINES):
        for sc in SEPARATION_SCENARIOS:
            for m in table[sc]:
                st = separation_study(sc, m)
                out[st.name] = st
    return {**out, **separation_sensitivity_studies()}


LEARNED_SCENARIOS = ("prediction", "scenario1", "scenario2", "scenario3")
LEARNED_PAIR = ("crs-aet+", "crs-aet-learned+")
"""``crs-aet+`` against itself with the learned predictor (baseline, focus)."""


def learned_studies() -> dict[str, Study]:
    """``crs-aet-learned+`` against ``crs-aet+`` on the scenarios of the paper's studies,
    named ``learned-<scenario>``: the paired difference is the learned predictor's effect."""
    base, focus = LEARNED_PAIR
    return {
        f"learned-{sc}": Study(
            f"learned-{sc}",
            resolve(sc),
            _presets(LEARNED_PAIR),
            baseline=base,
            focus=focus,
            title=f"Learned predictor on {sc}: {focus} against {base}",
        )
        for sc in LEARNED_SCENARIOS
    }


def all_studies() -> dict[str, Study]:
    """Every study: the paper's, the extra ones, the separation studies and the benchmark
    suite's scenarios."""
    from crsaet.experiments.suite import suite_studies

    return {
        **main_studies(),
        **extra_studies(),
        **learned_studies(),
        **separation_studies(),
        **suite_studies(),
    }


GROUPS = {
    "paper": ["prediction", "scenario1", "scenario2", "scenario3"],
    "learned": [f"learned-{sc}" for sc in LEARNED_SCENARIOS],
    "separation": [
        f"separation-{sc}-{m}" for sc in SEPARATION_SCENARIOS for m in SEPARATION_PLUS[sc]
    ],
    "separation-paper": [
        f"separation-{sc}-{m}" for sc in SEPARATION_SCENARIOS for m in SEPARATION_PAPER[sc]
    ],
    "separation-baselines": [
        f"separation-{sc}-{m}" for sc in SEPARATION_SCENARIOS for m in SEPARATION_BASELINES[sc]
    ],
}
"""Named groups of studies (and ``separation-sensitivity``, ``suite``, ``suite:FAMILY``,
``suite-learned``, ``suite-candidates``)."""


def resolve_studies(name: str) -> list[Study]:
    """A study by name, or a group (``paper``, ``learned``, ``suite``, ``suite:FAMILY``,
    ``suite-learned``, ``suite-candidates``)."""
    from crsaet.experiments.suite import SUITE_CANDIDATES, SUITE_METHODS, suite_studies
    from crsaet.scenarios.generate import FAMILIES

    if name == "suite":
        return list(suite_studies().values())
    if name == "suite-learned":
        return list(suite_studies(methods=LEARNED_PAIR).values())
    if name == "suite-candidates":
        return list(suite_studies(methods=(*SUITE_METHODS, *SUITE_CANDIDATES)).values())
    if name.startswith("suite:"):
        fam = name.removeprefix("suite:")
        if fam not in FAMILIES:
            raise CrsAetError(f"unknown suite family {fam!r}; choose one of: {', '.join(FAMILIES)}")
        return list(suite_studies([fam]).values())
    if name == "separation-sensitivity":
        return list(separation_sensitivity_studies().values())
    studies = {**main_studies(), **extra_studies(), **learned_studies(), **separation_studies()}
    if name in GROUPS:
        return [studies[n] for n in GROUPS[name]]
    if name in studies:
        return [studies[name]]
    suite = suite_studies()
    if name in suite:
        return [suite[name]]
    single = [n for n in studies if not n.startswith("separation-")]
    raise CrsAetError(
        f"unknown study {name!r}; choose one of: "
        f"{', '.join([*GROUPS, 'separation-sensitivity', *single])}, "
        "suite, suite:FAMILY, suite-learned, suite-candidates, diffusion-accuracy, or one "
        "study of a "
        "separation group (separation-SCENARIO-METHOD, separation-STUDY-VARIANT)"
    )
