"""The base of every configuration model: frozen, unknown keys rejected, strict scalars."""

from __future__ import annotations

import types
import typing
import warnings
from enum import Enum
from typing import Annotated, Any, ClassVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from crsaet.errors import ConfigDeprecationWarning

PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegFloat = Annotated[float, Field(ge=0.0)]
Probability = Annotated[float, Field(gt=0.0, lt=1.0)]
Point = tuple[float, float]


class Problems(ValueError):
    """Several located problems of one model, raised from a model validator.

    Each problem is ``(key path, message)``; the path is relative to the model that raised
    (``("uavs", 0, "position")``), so :func:`format_validation_error` can name it in full.
    """

    def __init__(self, problems: list[tuple[tuple[str | int, ...], str]]) -> None:
        self.problems = problems
        super().__init__("; ".join(f"{_path(loc)}: {msg}" for loc, msg in problems))


def _path(loc: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in loc)


def _scalar_kinds(annotation: Any) -> set[type]:
    """The scalar types a field annotation admits (through Annotated, unions, containers)."""
    if annotation is Any:
        return {object}
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _scalar_kinds(typing.get_args(annotation)[0])
    if origin is typing.Union or origin is types.UnionType:
        return set().union(*(_scalar_kinds(a) for a in typing.get_args(annotation)))
    if origin in (tuple, list, set, frozenset):
        args = [a for a in typing.get_args(annotation) if a is not Ellipsis]
        return set().union(*(_scalar_kinds(a) for a in args)) if args else {object}
    if origin is dict or annotation is dict:
        return {object}
    if isinstance(annotation, type):
        return {annotation}
    return {object}


def _strict_leaf(value: Any, kinds: set[type]) -> str | None:
    """Why ``value`` cannot stand where ``kinds`` are expected (None: let pydantic judge)."""
    if object in kinds or any(isinstance(k, type) and issubclass(k, BaseModel) for k in kinds):
        return None
    numeric = bool(kinds & {int, float})
    if isinstance(value, bool):
        if bool not in kinds and numeric:
            return "a boolean where a number belongs"
        return None
    if isinstance(value, str):
        if numeric and not any(issubclass(k, str) for k in kinds):
            return "a string where a number belongs; write the number without quotes"
        return None
    if bool in kinds and not numeric and isinstance(value, int | float):
        return "a number where true or false belongs"
    return None


class Frozen(BaseModel):
    """Base of every configuration model: immutable, unknown keys rejected, strict numbers.

    Every float of every model must be finite (``allow_inf_nan=False``); a boolean or a
    string is never read as a number, and a number never as a boolean (TOML integers are
    still accepted for float fields).
    """

    model_config = ConfigDict(
        frozen=True, extra="forbid", validate_default=True, allow_inf_nan=False
    )

    legacy_keys: ClassVar[dict[str, tuple[str, str]]] = {}
    """Deprecated keys that still load: old key -> (group, key) of the nested model."""
    key_path: ClassVar[str] = ""
    """Where the model sits in a method or scenario, to name keys in messages."""

    @model_validator(mode="before")
    @classmethod
    def _legacy_keys(cls, data: Any) -> Any:
        if cls.legacy_keys and isinstance(data, dict):
            return upgrade_keys(cls, data)
        return data

    @field_validator("*", mode="before")
    @classmethod
    def _strict_scalars(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name or "")
        if field is None:
            return value
        kinds = _scalar_kinds(field.annotation)
        leaves = value if isinstance(value, list | tuple) else [value]
        for leaf in leaves:
            why = _strict_leaf(leaf, kinds)
            if why is not None:
                raise ValueError(why)
        return value


def upgrade_keys(model: type[BaseModel], data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with every deprecated key of ``model`` (and of its sub-models) moved to its
    new place, each with a :class:`~crsaet.errors.ConfigDeprecationWarning` naming the new key.

    Raises:
        Problems: an old key and its new key are both given.
    """
    out = dict(data)
    for key, value in data.items():
        sub = _sub_model(model, key)
        if sub is not None and isinstance(value, dict):
            out[key] = upgrade_keys(sub, value)
    legacy: dict[str, tuple[str, str]] = getattr(model, "legacy_keys", {})
    where = getattr(model, "key_path", "")
    prefix = f"{where}." if where else ""
    problems: list[tuple[tuple[str | int, ...], str]] = []
    for old in [k for k in out if k in legacy]:
        group, new = legacy[old]
        value = out.pop(old)
        target = out.get(group)
        target = target.model_dump() if isinstance(target, BaseModel) else dict(target or {})
        if new in target:
            problems.append(
                (
                    (old,),
                    f"{prefix}{old} is the deprecated name of {prefix}{group}.{new}, which is "
                    f"given too; keep only {prefix}{group}.{new}",
                )
            )
            continue
        target[new] = value
        out[group] = target
        warnings.warn(
            f"{prefix}{old} is deprecated; write {prefix}{group}.{new}",
            ConfigDeprecationWarning,
            stacklevel=2,
        )
    if problems:
        raise Problems(problems)
    return out


def legacy_layout(model: type[BaseModel], data: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`upgrade_keys`: ``data`` (a dump of ``model``) with every value
    that has a deprecated flat key back under that key, and groups left empty removed.

    Stored identities are computed in this layout, so nesting keys changes no identity.
    """
    out = dict(data)
    for key, value in data.items():
        sub = _sub_model(model, key)
        if sub is not None and isinstance(value, dict):
            out[key] = legacy_layout(sub, value)
    for old, (group, new) in getattr(model, "legacy_keys", {}).items():
        target = out.get(group)
        if isinstance(target, dict) and new in target:
            target = dict(target)
            out[old] = target.pop(new)
            out[group] = target
    for group in {g for g, _ in getattr(model, "legacy_keys", {}).values()}:
        if out.get(group) == {}:
            del out[group]
    return out


def _sub_model(model: type[BaseModel], key: str) -> type[BaseModel] | None:
    """The model class of field ``key`` of ``model`` (through ``X | None``), if it has one."""
    field = model.model_fields.get(key)
    if field is None:
        return None
    for c in (field.annotation, *typing.get_args(field.annotation)):
        if isinstance(c, type) and issubclass(c, BaseModel):
            return c
    return None


# --------------------------------------------------------------------------- errors
def located_problems(
    exc: ValidationError, root: type[BaseModel] | None = None
) -> list[tuple[tuple[str | int, ...], str]]:
    """Every problem of ``exc`` as ``(key path, message)``, one per mistake.

    A model validator's :class:`Problems` are unfolded under the model's own path; errors of
    the alternatives of one union (``int | None``) are reported once.
    """
    out: list[tuple[tuple[str | int, ...], str]] = []
    seen: set[tuple[str | int, ...]] = set()
    if root is None:
        from crsaet.config.scenario import Scenario  # the default root; imports base

        root = Scenario
    model = root
    for err in exc.errors():
        loc = tuple(err["loc"])
        kind = err["type"]
        cause = (err.get("ctx") or {}).get("error")
        if isinstance(cause, Problems):
            for sub, msg in cause.problems:
                out.append(((*loc, *sub), msg))
            continue
        # the union member tag ("int", "none", "function-after[...]") is not a key
        while loc and isinstance(loc[-1], str) and not _is_key(loc, model):
            loc = loc[:-1]
        if loc in seen:
            continue
        seen.add(loc)
        if kind == "extra_forbidden":
            allowed = _allowed_keys(loc[:-1], model)
            hint = (
                f"unknown key; allowed keys here: {', '.join(allowed)}"
                if allowed
                else "unknown key"
            )
            out.append((loc, hint))
        elif kind == "missing":
            out.append((loc, "required key is missing"))
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if kind == "finite_number":
                msg = "must be a finite number (nan and inf are not allowed)"
            inp = err.get("input")
            if loc and not isinstance(inp, dict | list | tuple):
                msg += f" (got {_show(inp)})"
            out.append((loc, msg))
    return out


def _show(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, Enum):
        return repr(value.value)
    return repr(value)


_UNION_TAGS = {"int", "float", "bool", "str", "none", "tuple", "list", "dict"}


def _is_key(loc: tuple[Any, ...], root: type[BaseModel]) -> bool:
    """False when the last element of ``loc`` is a union member's tag, not a key."""
    last = str(loc[-1])
    if "[" not in last and last not in _UNION_TAGS:
        return True
    return last in _allowed_keys(loc[:-1], root)


def format_validation_error(
    exc: ValidationError, source: str, root: type[BaseModel] | None = None
) -> str:
    """One line per mistake, each naming the source, the key path and the fix.

    ``root`` is the model the key paths start from (default: :class:`Scenario`).
    """
    lines = []
    for loc, msg in located_problems(exc, root):
        lines.append(f"{source}: {_path(loc) or '(whole file)'}: {msg}")
    return "\n".join(lines)


def _allowed_keys(loc: tuple[Any, ...], root: type[BaseModel]) -> list[str]:
    model: Any = root
    for part in loc:
        if isinstance(part, int):
            continue
        field = getattr(model, "model_fields", {}).get(part)
        if field is None:
            return []
        ann = field.annotation
        inner = getattr(ann, "__args__", None)
        candidates = [ann, *(inner or [])]
        nxt = next(
            (c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None
        )
        if nxt is None:
            for c in candidates:
                for a in getattr(c, "__args__", ()) or ():
                    if isinstance(a, type) and issubclass(a, BaseModel):
                        nxt = a
        if nxt is None:
            return []
        model = nxt
    return sorted(getattr(model, "model_fields", {}))
