"""Built-in scenarios: TOML files shipped in the package (SPEC §10).

A name of this registry or a path to a user's TOML file works wherever a scenario is asked
for.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from crsaet.config import Scenario, load_scenario, scenario_from_dict
from crsaet.errors import ScenarioError

_PACKAGE = "crsaet.scenarios"


def builtin_names() -> list[str]:
    """Names of the built-in scenarios, sorted."""
    files = resources.files(_PACKAGE).iterdir()
    return sorted(f.name.removesuffix(".toml") for f in files if f.name.endswith(".toml"))


def builtin_path(name: str) -> Path:
    """Path of a built-in scenario file."""
    return Path(str(resources.files(_PACKAGE).joinpath(f"{name}.toml")))


def resolve(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name, or a user's scenario file by path."""
    text = str(name_or_path)
    if text in builtin_names():
        return load_scenario(builtin_path(text))
    p = Path(text)
    if p.suffix == ".toml" or p.exists() or "/" in text:
        return load_scenario(p)
    raise ScenarioError(
        f"{text!r} is neither a built-in scenario ({', '.join(builtin_names())}) nor a "
        "path to a .toml file"
    )


__all__ = ["builtin_names", "builtin_path", "resolve", "scenario_from_dict"]
