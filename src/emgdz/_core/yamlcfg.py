"""YAML configs parsed at the edge into frozen dataclasses; unknown keys raise."""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import yaml

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")


def packaged(name: str) -> Path:
    """Path of a config shipped with emgdz, e.g. ``packaged("robot/able.yaml")``."""
    return Path(str(resources.files("emgdz") / "configs" / name))


def from_dict(cls: type[T], data: dict[str, Any] | None, *, source: str = "config") -> T:
    """Build a frozen dataclass from a mapping; unknown keys raise ``ValueError``."""
    data = dict(data or {})
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(names)
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {sorted(unknown)} for {cls.__name__}; "
                         f"valid keys: {sorted(names)}")
    missing = [n for n, f in names.items() if n not in data
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ValueError(f"{source}: missing key(s) {missing} for {cls.__name__}")
    kw = {}
    for k, v in data.items():
        ann = str(names[k].type)
        if isinstance(v, list):
            v = tuple(float(x) if "float" in ann and isinstance(x, int) else x for x in v)
        elif ann == "float" and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        kw[k] = v
    return cls(**kw)


def load_yaml(cls: type[T], path: str | Path, **overrides) -> T:
    """Read a YAML file into ``cls``; keyword overrides replace keys."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        raise FileNotFoundError(f"config file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: invalid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    data.update(overrides)
    return from_dict(cls, data, source=str(path))


def to_dict(obj: Any) -> dict[str, Any]:
    return dataclasses.asdict(obj)
