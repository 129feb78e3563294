"""``abfcert train barrier --set KEY=VALUE``: a preset's barrier settings, one field at a time.

A key names a scalar field of :class:`~abfcert.learn.adversarial.BarrierConfig`, or of one of
its nested settings (``safe.n_safe``, ``weights.m_l``); the value is parsed as that field's
type (int, float, bool), never evaluated; an integer (a count, a size or a seed) must be
≥ 0. The candidate's provenance records the command, and
its settings the resulting config, so a run with overrides is reproducible from either.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields, is_dataclass, replace
from typing import Any

from abfcert.errors import InputError

_BOOLS = {"true": True, "false": False, "1": True, "0": False}


def _parse(key: str, text: str, current: Any) -> Any:
    if isinstance(current, bool):
        if text.lower() not in _BOOLS:
            raise InputError(f"--set {key}: {text!r} is not a bool (true or false)")
        return _BOOLS[text.lower()]
    try:
        if isinstance(current, int):
            number = int(text)
            if number < 0:  # every integer setting is a count, a size or a seed
                raise InputError(f"--set {key}: {text!r} is negative")
            return number
        value = float(text)
    except ValueError:
        kind = "an integer" if isinstance(current, int) else "a number"
        raise InputError(f"--set {key}: {text!r} is not {kind}") from None
    if not math.isfinite(value):
        raise InputError(f"--set {key}: {text!r} is not finite")
    return value


def _scalar_fields(obj: Any) -> dict[str, Any]:
    return {
        f.name: getattr(obj, f.name)
        for f in fields(obj)
        if isinstance(getattr(obj, f.name), (bool, int, float))
    }


def _set(obj: Any, path: list[str], text: str, key: str) -> Any:
    name = path[0]
    names = {f.name for f in fields(obj)}
    if name not in names:
        raise InputError(f"--set {key}: no setting {name!r} (one of: {', '.join(sorted(names))})")
    current = getattr(obj, name)
    if len(path) > 1:
        if not is_dataclass(current):
            raise InputError(f"--set {key}: {name!r} has no fields")
        return replace(obj, **{name: _set(current, path[1:], text, key)})
    if name not in _scalar_fields(obj):
        raise InputError(f"--set {key}: {name!r} is not a number or a bool")
    return replace(obj, **{name: _parse(key, text, current)})


def apply_overrides(cfg: Any, items: Sequence[str]) -> Any:
    """``cfg`` with each ``KEY=VALUE`` of ``items`` applied in order."""
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set {item!r}: expected KEY=VALUE")
        cfg = _set(cfg, key.strip().split("."), text.strip(), key.strip())
    return cfg
