"""Method models (SPEC §9): prediction, allocation and planner parameters, and presets' shape."""

from __future__ import annotations

import copy
import math
from enum import StrEnum
from typing import Annotated, Any, ClassVar, Literal, Self

from pydantic import (
    AfterValidator,
    BaseModel,
    Field,
    ModelWrapValidatorHandler,
    PrivateAttr,
    ValidationError,
    create_model,
    model_validator,
)

from crsaet.config.base import (
    Frozen,
    NonNegFloat,
    PositiveFloat,
    Problems,
    _sub_model,
    format_validation_error,
    legacy_layout,
    upgrade_keys,
)
from crsaet.errors import MethodError


# --------------------------------------------------------------------------- methods
def _builtin_name(enum: type[StrEnum]) -> AfterValidator:
    """Stage names are open (a package may register its own); built-in ones become members."""

    def convert(name: str) -> str:
        try:
            return enum(name)
        except ValueError:
            return name

    return AfterValidator(convert)


class DiffusionForm(StrEnum):
    """How the directional Laplacian is discretised (:mod:`crsaet.prediction.graph`)."""

    ROW_SUM = "row-sum"
    """SPEC Eq. 29: cells gather from upwind."""
    FLUX = "flux"
    """Conservative for every heading field."""


class PredictorKind(StrEnum):
    """The built-in predictors (others may be registered: :mod:`crsaet.registry`)."""

    NONE = "none"
    GAUSSIAN = "gaussian"
    ISOTROPIC = "isotropic"
    DIRECTIONAL = "directional"
    LEARNED = "learned"


class PredictionConfig(Frozen):
    """Prediction stage parameters (SPEC §5)."""

    kind: Annotated[str, _builtin_name(PredictorKind)] = PredictorKind.DIRECTIONAL
    """A registered predictor's name (``crsaet methods`` lists them)."""
    gamma: Annotated[float, Field(ge=0.0)] = 0.1
    """Diffusion coefficient gamma."""
    dt: PositiveFloat = 1.0
    """Diffusion time step."""
    sigma_s: PositiveFloat = 100.0
    """Edge-weight length scale [m]."""
    sigma_theta: PositiveFloat = math.pi / 6
    """Directional kernel width [rad]."""
    lambda_d: NonNegFloat = 0.5
    """Stretching gain."""
    w_o: PositiveFloat = 2.0
    """Stretching boost inside the escape sector."""
    influence_radius: PositiveFloat | None = None
    """R_inf [m]; None = the prior's spread delta_0."""
    connectivity: Literal[4, 8] = 8
    """Grid-graph connectivity, 4 or 8."""
    adaptive: bool = False
    """Re-estimate the escape direction from the track's own motion each step."""
    diffusion_form: DiffusionForm = DiffusionForm.ROW_SUM
    """Directional Laplacian: "row-sum" (SPEC Eq. 29, cells gather from upwind) or "flux"
    (conservative for every heading field); see docs/prediction.md."""
    substeps: Annotated[int, Field(ge=1)] | None = None
    """Forward-Euler substeps per prediction (each of dt / substeps); None = the fewest
    that keep gamma * dt / substeps * max degree < 1 (1 for the defaults)."""
    gate_steps: Annotated[int, Field(ge=1)] = 3
    """P of the track gate R_gate = v T_s P + 2 dx [steps] (the planner horizon)."""
    adaptive_gain: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    """Exponential smoothing gain of a track's velocity, used when ``adaptive``."""
    learned_weights: str | None = None
    """Weights (.npz) of the ``learned`` predictor; None = the shipped ``learned-v1``."""
    peak_hold: bool = False
    """Never let prediction lower a cell: p_s = max(p, predicted p) (an option beyond the
    paper: diffusion then carries probability along with the targets without eroding the
    evidence a confirmation needs; docs/prediction.md)."""
    flee_speed: PositiveFloat | None = None
    """[m/s] Escape-field advection, beyond the paper: each cell within R_t of a UAV the map's
    owner knows also takes the largest posterior up to ``flee_speed * T_s`` upstream along
    Eq. 6's escape field (where a target fleeing those UAVs at that speed could have come
    from); None = off (:mod:`crsaet.prediction.escape`, docs/prediction.md)."""
    reacquire: bool = True
    """When no cell of the gate holds a fix (one detection's evidence over the background),
    search the disc the target can have reached since the track's last fix for one (False:
    the SPEC §5.1 gate only)."""
    reacquire_search: bool = False
    """Beyond the paper, with ``reacquire``: a track with no fix in that disc is searched
    for at the disc's most probable cell (ties: nearest the dead-reckoned position) rather
    than at the gate's (docs/prediction.md)."""


class AllocatorKind(StrEnum):
    """The built-in allocators (others may be registered: :mod:`crsaet.registry`)."""

    NONE = "none"
    IMRAA = "imraa"
    DHBA = "dhba"


class TrackSource(StrEnum):
    """Where the tracks that the allocator works on come from."""

    BELIEF = "belief"
    """Each UAV's own tracks, kept from its maps and the intel reports (every method)."""
    TRUTH = "truth"
    """The targets' true states (a truth-fed tracker): only reference methods, such as the
    ``oracle`` preset, may choose it, and they must say ``reference = true``."""


AuctionScope = Literal["global", "heard"]
"""Who takes part in an auction: every active UAV (``global``, the paper: every bid arrives)
or, for each UAV, the UAVs it hears now (``heard``: nothing beyond radio range arrives)."""


class AuctionConfig(Frozen):
    """The IMRAA auction (SPEC §6, Eq. 36-37, Algorithm 1; docs/allocation.md)."""

    price: float = 0.8
    """Local public price p_ij."""
    max_rounds: Annotated[int, Field(ge=1)] = 100
    min_bid: float | None = None
    """Bids b_ij below this are withdrawn; None keeps every bid (the price is uniform, so
    with utilities <= 1 and price 0.8 bids are usually negative and still win)."""
    fill_first: bool = True
    """Raise target capacity level by level (every target gets its first UAV before any
    gets a second, up to n_max); False = capacity n_max from the first round."""
    scope: AuctionScope = "global"
    """"global" = one auction over every active UAV (every bid arrives, the paper);
    "heard" = each UAV auctions with the UAVs it hears now, counting the targets others
    claimed when last heard (at most ``memory`` steps ago) as taken."""
    memory: Annotated[int, Field(ge=0)] = 5
    """[steps] How long a target claim heard from a UAV now out of range is respected."""


class BearingConfig(Frozen):
    """Algorithm 1 line 7: the eligibility limit |dpsi_ij| <= dpsi_max (SPEC §6 Decision)."""

    limit: bool = False
    """Make a target eligible only within ``angle`` of the UAV's heading (off by default:
    a fixed-wing UAV turns towards a target behind it over several steps)."""
    angle: PositiveFloat | None = None
    """[rad] |dpsi_ij| allowed by the limit; None = the fleet's dpsi_max."""


class TargetProximityConfig(Frozen):
    """P_target of the propagation (SPEC §6, Eq. 35): the identity or a proximity graph."""

    enabled: bool = False
    """P_target from a target-proximity graph instead of the identity."""
    radius: PositiveFloat = 1600.0
    """[m] Two track estimates closer than this are linked in the target-proximity graph
    (default 2 R_s: one sensor footprint's width, so one pass can cover both)."""


class DhbaConfig(Frozen):
    """The DHBA baseline (one-hop Hungarian assignment, ref. [42])."""

    load_term: bool = True
    """Keep Eq. 31's load term as slot values rho (1 - k / n_max) of the k-th copy of each
    target; False drops the term."""


class CoverageConfig(Frozen):
    """Search regions for the UAVs the auction leaves without a target (beyond the paper,
    :mod:`crsaet.allocation.coverage`, docs/allocation.md)."""

    tasks: bool = False
    """Give idle UAVs search regions valued on their own maps, one UAV per region."""
    map: Literal["probability", "uncertainty"] = "probability"
    """The map a region is valued on: the predicted probability or the uncertainty."""
    fixes: bool = True
    """Regions holding a fix (one detection's evidence) come first; the goal is the fix."""
    region: PositiveFloat = 1600.0
    """[m] Side of a square search region (default 2 R_s: one sensor footprint wide)."""
    distance: PositiveFloat = 3000.0
    """[m] Distance scale of a region's score v exp(-d / distance)."""
    hysteresis: NonNegFloat = 0.2
    """Relative bonus of the region a UAV held at the previous step (against dithering)."""
    deconflict: AuctionScope = "global"
    """"global": one region auction over every idle UAV; "heard": each UAV auctions only
    with the UAVs it hears now, and avoids the regions others claimed when last heard."""
    memory: Annotated[int, Field(ge=0)] = 5
    """[steps] How long a claim heard from a UAV now out of range is respected."""


class AllocationConfig(Frozen):
    """Allocation stage parameters (SPEC §6): the utility of Eq. 31-35 at the top, one
    group per mechanism (the auction, the bearing limit, P_target, DHBA, coverage tasks)."""

    legacy_keys: ClassVar[dict[str, tuple[str, str]]] = {
        **{k: ("auction", k) for k in ("price", "max_rounds", "min_bid", "fill_first")},
        "auction_scope": ("auction", "scope"),
        "auction_memory": ("auction", "memory"),
        "bearing_limit": ("bearing", "limit"),
        "bearing_limit_angle": ("bearing", "angle"),
        "target_graph": ("target_proximity", "enabled"),
        "target_graph_radius": ("target_proximity", "radius"),
        "dhba_load_term": ("dhba", "load_term"),
        **{
            f"coverage_{k}": ("coverage", k)
            for k in (
                "tasks", "map", "fixes", "region", "distance", "hysteresis", "deconflict",
                "memory",
            )
        },
    }  # fmt: skip
    """The flat keys of before the groups (deprecated): old key -> (group, key)."""
    key_path: ClassVar[str] = "allocation"

    kind: Annotated[str, _builtin_name(AllocatorKind)] = AllocatorKind.IMRAA
    """A registered allocator's name (``crsaet methods`` lists them)."""
    tracks: TrackSource = TrackSource.BELIEF
    """The tracks allocated on: the UAVs' own (``belief``) or the truth (``truth``)."""
    alpha: float = 0.4
    """Eq. 31: weight of the nearness term 1 - d_ij / d_max."""
    beta: float = 0.3
    """Eq. 31: weight of the quadratic term (d_ij / d_max)^2."""
    rho: float = 0.3
    """Eq. 31: weight of the load term 1 - n_j / n_max."""
    n_max: Annotated[int, Field(ge=1)] = 2
    """Capacity: the most UAVs one target takes."""
    d_max: PositiveFloat = 6000.0
    """[m]."""
    clip_distance: bool = True
    """Clip d_ij / d_max to [0, 1] in Eq. 31 (beyond d_max the quadratic term would make
    the farthest target the most attractive)."""
    mu: NonNegFloat = 0.2
    """Neighbour-utility propagation weight (subtracted, SPEC §6 sign Decision)."""
    nu: NonNegFloat = 0.1
    """Target-graph propagation weight."""
    auction: AuctionConfig = AuctionConfig()
    bearing: BearingConfig = BearingConfig()
    target_proximity: TargetProximityConfig = TargetProximityConfig()
    dhba: DhbaConfig = DhbaConfig()
    coverage: CoverageConfig = CoverageConfig()

    @model_validator(mode="before")
    @classmethod
    def _removed_kinds(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("kind") == "oracle":
            raise Problems(
                [
                    (
                        ("kind",),
                        "'oracle' is no longer an allocator kind: use the method preset "
                        '\'oracle\', or kind = "imraa" with tracks = "truth" and the '
                        "method's reference = true",
                    )
                ]
            )
        return data


class PlannerKind(StrEnum):
    """The built-in planners (others may be registered: :mod:`crsaet.registry`)."""

    DCRTO = "dcrto"
    GREEDY = "greedy"
    SWEEP = "sweep"


class PlannerWeights(Frozen):
    """Weights of the DC-RTO objective's terms (SPEC §7, Eq. 21)."""

    w1: float = 100.0
    """Weight of J_T."""
    w2: float = 80.0
    """Weight of J_F."""
    w3: float = 20.0
    """Weight of C1."""
    w4: float = 100.0
    """Weight of C2."""
    w5: float = 1.0e5
    """Weight of C3."""
    w_assign: float = 50.0
    """w_A, weight of the progress towards the assigned target [per step of d]."""
    w_border: float = 1.0e3
    """Weight of the soft border cost [per m outside]."""


class RepulsionConfig(Frozen):
    """The neighbour repulsion of the collision cost C2 (SPEC §7, Eq. 13)."""

    gain: NonNegFloat = 1.0
    """k_f of Eq. 13."""
    decay: NonNegFloat = 0.1
    """omega_f of Eq. 13 per D_safe: F = k_f exp(-omega_f D / D_safe) (docs/planning.md)."""
    sector: Annotated[float, Field(gt=0.0, le=math.pi)] = 0.75 * math.pi
    """phi_max [rad]: half-angle of the sector ahead in which neighbours repel."""


class PsoConfig(Frozen):
    """The particle swarm that maximises the DC-RTO objective (:mod:`crsaet.planning.pso`).

    These are the only PSO defaults: :func:`crsaet.planning.pso.maximise` reads them here.
    """

    particles: Annotated[int, Field(ge=2)] = 20
    iterations: Annotated[int, Field(ge=1)] = 50
    inertia: float = 0.72
    cognitive: float = 1.49
    social: float = 1.49
    velocity_clamp: Annotated[float, Field(gt=0.0, le=1.0)] = 0.25
    """Speed limit per iteration, as a fraction of the box width 2 dpsi_max."""


class GreedyConfig(Frozen):
    """The one-step greedy reference planner (:mod:`crsaet.planning.greedy`)."""

    candidates: Annotated[int, Field(ge=2)] = 15
    """Heading changes compared, evenly spread over +-dpsi_max."""


class SweepConfig(Frozen):
    """The parallel-track sweep reference planner (:mod:`crsaet.planning.sweep`)."""

    overlap: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.1
    """Fraction of a lane's width shared with the next lane."""


class SafetyConfig(Frozen):
    """The guards every planner's command passes: no-fly zones and separation."""

    candidates: Annotated[int, Field(ge=3)] = 61
    """First commands examined when the planned one fails the no-fly-zone check."""
    samples: Annotated[int, Field(ge=2)] = 16
    """Path samples per step in the no-fly-zone and separation checks."""
    separation_guard: bool = True
    """Beyond the paper: the separation guarantee (docs/planning.md). Every UAV's committed
    plan (this step, then a loiter circle) stays D_safe from its neighbours' committed
    plans; lower UAV ids have right of way; zones take priority. False leaves the paper's
    soft C2 alone."""


class PlannerConfig(Frozen):
    """Planning stage parameters (SPEC §7), one group per concern."""

    legacy_keys: ClassVar[dict[str, tuple[str, str]]] = {
        **{w: ("weights", w) for w in ("w1", "w2", "w3", "w4", "w5", "w_assign", "w_border")},
        **{k: ("pso", k) for k in ("particles", "iterations", "inertia", "cognitive", "social")},
        "velocity_clamp": ("pso", "velocity_clamp"),
        "repulsion_gain": ("repulsion", "gain"),
        "repulsion_decay": ("repulsion", "decay"),
        "repulsion_sector": ("repulsion", "sector"),
        "greedy_candidates": ("greedy", "candidates"),
        "sweep_overlap": ("sweep", "overlap"),
        "safety_candidates": ("safety", "candidates"),
        "safety_samples": ("safety", "samples"),
        "separation_guard": ("safety", "separation_guard"),
    }
    """The flat keys of before the groups (deprecated): old key -> (group, key)."""
    key_path: ClassVar[str] = "planner"

    kind: Annotated[str, _builtin_name(PlannerKind)] = PlannerKind.DCRTO
    """A registered planner's name (``crsaet methods`` lists them)."""
    horizon: Annotated[int, Field(ge=1, le=10)] = 3
    """P = N [steps]."""
    weights: PlannerWeights = PlannerWeights()
    repulsion: RepulsionConfig = RepulsionConfig()
    pso: PsoConfig = PsoConfig()
    greedy: GreedyConfig = GreedyConfig()
    sweep: SweepConfig = SweepConfig()
    safety: SafetyConfig = SafetyConfig()


DEFAULT_METHOD = "crs-aet-escape+"
"""The preset ``crsaet run`` flies when no method is named; the benchmark suite's paired
differences are against it (docs/results.md, "The benchmark suite v1")."""


class MethodConfig(Frozen):
    """A complete method: prediction + allocation + planning stages."""

    name: str = "custom"
    description: str = ""
    reference: bool = False
    """True for reference bounds that read ground truth (oracle); marked in every output."""
    prediction: PredictionConfig = PredictionConfig()
    allocation: AllocationConfig = AllocationConfig()
    planner: PlannerConfig = PlannerConfig()

    @model_validator(mode="after")
    def _truth_is_a_reference(self) -> Self:
        if self.allocation.tracks is TrackSource.TRUTH and not self.reference:
            raise Problems(
                [
                    (
                        ("allocation", "tracks"),
                        "'truth' reads the targets' true states: only a reference method "
                        "may do so (set reference = true)",
                    )
                ]
            )
        return self

    def with_overrides(
        self, overrides: dict[str, Any] | MethodOverrides | None, source: str = "method"
    ) -> MethodConfig:
        """Return a copy with nested overrides applied (and validated).

        Deprecated keys are moved to their new place first (a
        :class:`~crsaet.errors.ConfigDeprecationWarning` names each). ``source`` names
        where the overrides came from in an error (``--set``).
        """
        if isinstance(overrides, MethodOverrides):
            overrides = overrides.values()
        if not overrides:
            return self
        try:
            data = _deep_merge(self.model_dump(), upgrade_keys(MethodConfig, overrides))
            return MethodConfig.model_validate(data)
        except Problems as exc:
            raise MethodError(
                "\n".join(f"{source}: {'.'.join(map(str, loc))}: {m}" for loc, m in exc.problems)
            ) from None
        except ValidationError as exc:
            raise MethodError(format_validation_error(exc, source, MethodConfig)) from None


def identity(method: MethodConfig) -> dict[str, Any]:
    """The method's non-default values, in the flat key layout of before the key groups.

    What identifies a method in the results store: an option added with a default, or a key
    moved into a group, leaves every stored identity unchanged.
    """
    return legacy_layout(MethodConfig, method.model_dump(mode="json", exclude_defaults=True))


def _partial(model: type[BaseModel]) -> type[Frozen]:
    """``model`` with every key optional (None = not given), sub-models partial too.

    Each given value is validated as in ``model`` (types, bounds, deprecated keys).
    """
    fields: dict[str, Any] = {}
    for key, info in model.model_fields.items():
        sub = _sub_model(model, key)
        ann: Any = _partial(sub) if sub is not None else info.annotation
        if sub is None and info.metadata:
            ann = Annotated[(ann, *info.metadata)]
        fields[key] = (ann | None, Field(default=None, description=info.description))
    name = model.__name__.removesuffix("Config") + "Overrides"
    partial = create_model(name, __base__=Frozen, **fields)
    partial.legacy_keys = getattr(model, "legacy_keys", {})
    partial.key_path = getattr(model, "key_path", "")
    return partial


class MethodOverrides(_partial(MethodConfig)):  # type: ignore[misc]  # generated fields
    """A scenario's ``[method]`` table: any key of :class:`MethodConfig`, each optional.

    Every given value is validated where it stands (``method.planner.pso.particles``);
    :meth:`values` gives the nested overrides for :meth:`MethodConfig.with_overrides`. The
    table as written is kept (:attr:`source`): a scenario's content hash is computed from
    it, so stored results stay current whichever key names the table uses.
    """

    _source: dict[str, Any] = PrivateAttr(default_factory=dict)

    @model_validator(mode="wrap")
    @classmethod
    def _keep_source(cls, data: Any, handler: ModelWrapValidatorHandler[Self]) -> Self:
        out = handler(data)
        if isinstance(data, dict):
            out._source = copy.deepcopy(data)
        return out

    @property
    def source(self) -> dict[str, Any]:
        """The table as written (deprecated keys included)."""
        return copy.deepcopy(self._source)

    def values(self) -> dict[str, Any]:
        """The given values as nested overrides, deprecated keys moved to their new place."""
        return self.model_dump(exclude_unset=True)


def _deep_merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out
