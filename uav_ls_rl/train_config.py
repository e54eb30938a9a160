# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Training configurations from the command line and YAML files.

Every field of :class:`uav_ls_rl.dqn.DqnConfig` can be set, by ``--set FIELD=VALUE`` or by
a YAML mapping ``FIELD: VALUE`` (``--config FILE.yaml``). The set of fields, their types
and their defaults come from the dataclass itself, so a field added there is settable
here with no further change. Values are checked for type and range; an unknown field or a
bad value is a one-line :class:`UserError`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import yaml

from uav_ls_rl.dqn import DqnConfig, PRESETS, preset
from uav_ls_rl.env import OBSERVATION_ENCODINGS
from uav_ls_rl.errors import UserError

#: Fields that are fractions in [0, 1].
_FRACTIONS = {"exploring_starts", "spot_starts", "eps_start", "eps_end"}
#: Numeric fields that may be 0 (every other number must be positive).
_MAY_BE_ZERO = {"off_grid_penalty", "failed_return_penalty",
                "landing_bonus"} | _FRACTIONS


def field_names() -> tuple[str, ...]:
    """The settable fields, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(DqnConfig))


def _check(name: str, value: Any, default: Any, source: str) -> Any:
    """``value`` converted to the type of the field's default, or a one-line UserError."""
    def fail(reason: str) -> UserError:
        return UserError(f"{source}: {name}: {reason}")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise fail(f"must be true or false, got {value!r}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise fail(f"must be a string, got {value!r}")
        if name == "encoding" and value not in OBSERVATION_ENCODINGS:
            raise fail(f"must be one of {', '.join(OBSERVATION_ENCODINGS)}, got {value!r}")
        if name == "preset" and value not in PRESETS:
            raise fail(f"must be one of {', '.join(PRESETS)}, got {value!r}")
        return value
    if isinstance(default, tuple):
        if (not isinstance(value, (list, tuple)) or not value
                or not all(type(v) is int and v > 0 for v in value)):
            raise fail(f"must be a non-empty list of positive integers, got {value!r}")
        return tuple(value)
    if isinstance(value, str) and isinstance(default, float):
        try:                  # YAML 1.1 reads 1e-3 (no dot) as a string
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(f"must be a number, got {value!r}")
    if isinstance(default, int):
        if not isinstance(value, int):
            raise fail(f"must be an integer, got {value!r}")
    elif not math.isfinite(value):
        raise fail(f"must be finite, got {value!r}")
    if name in _FRACTIONS and not 0 <= value <= 1:
        raise fail(f"must be in [0, 1], got {value!r}")
    if name == "gamma" and not 0 < value <= 1:
        raise fail(f"must be in (0, 1], got {value!r}")
    if name in _MAY_BE_ZERO and value < 0:
        raise fail(f"must not be negative, got {value!r}")
    if name not in _MAY_BE_ZERO and not value > 0:
        raise fail(f"must be positive, got {value!r}")
    return type(default)(value)


def parse_assignments(assignments: list[str]) -> dict[str, Any]:
    """``["n_step=8", "hidden=[64, 64]"]`` as a mapping; values are read as YAML scalars."""
    values: dict[str, Any] = {}
    for text in assignments:
        name, sep, raw = text.partition("=")
        if not sep or not name.strip():
            raise UserError(f"--set {text!r}: expected FIELD=VALUE")
        try:
            values[name.strip()] = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            raise UserError(f"--set {text!r}: the value is not valid YAML") from None
    return values


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The mapping of a ``--config`` YAML file (a one-line UserError if it is not one)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read the config file ({exc.__class__.__name__})") \
            from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise UserError(f"{path}: not valid YAML{where}") from None
    if data is None:
        return {}
    if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
        raise UserError(f"{path}: must be a mapping of DqnConfig fields to values")
    return data


def build_config(preset_name: str | None, layers: list[tuple[str, dict[str, Any]]]) -> DqnConfig:
    """The preset (``default`` if None) with each ``(source, values)`` layer applied in order.

    A layer may name the base preset with ``preset`` (it must agree with ``preset_name``
    and any earlier layer); the base is chosen first, then every other value applied.
    """
    known = field_names()
    chosen = preset_name
    for source, values in layers:
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise UserError(f"{source}: unknown field {unknown[0]!r} (DqnConfig fields: "
                            f"{', '.join(known)})")
        if "preset" in values:
            name = _check("preset", values["preset"], "default", source)
            if chosen is not None and name != chosen:
                raise UserError(f"{source}: preset {name!r} contradicts the preset "
                                f"{chosen!r} given before")
            chosen = name
    base = preset(chosen or "default")
    changes = {name: _check(name, value, getattr(base, name), source)
               for source, values in layers for name, value in values.items()
               if name != "preset"}
    return dataclasses.replace(base, **changes)


def config_yaml(cfg: DqnConfig) -> str:
    """A configuration as the YAML that ``--config`` reads back."""
    return yaml.safe_dump(cfg.to_dict(), sort_keys=False, default_flow_style=None)
