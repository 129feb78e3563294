"""The learner's tests need the learn extra (torch, gymnasium, stable-baselines3, scikit-learn);
without it they are skipped with the reason."""

from __future__ import annotations

import importlib.util

import pytest

MISSING = [
    m
    for m in ("torch", "gymnasium", "stable_baselines3", "sklearn")
    if importlib.util.find_spec(m) is None
]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if not MISSING:
        return
    skip = pytest.mark.skip(
        reason=f"needs the learn extra (missing: {', '.join(MISSING)}; pip install 'abfcert[learn]')"
    )
    for item in items:
        if "tests/learn/" in str(item.fspath):
            item.add_marker(skip)
