"""The runtime safety monitor: sound backward reachability to the leaking regions.

``make_monitor`` turns a signed interval-mode certificate and its candidate into per-cell
*levels* (the first control period in which a leak, an outside cell or the domain's edge may be
reached, under every disturbance and hidden state); ``sign_monitor`` signs them into a monitor
file tied to the certificate's digest; ``Monitor.load(path)`` verifies such a file and
``check(x)`` / ``check_many(X)`` read it in O(1) per state. The proofs are in
:mod:`abfcert.monitor.enclosure` (one period) and :mod:`abfcert.monitor.levels` (N periods).
The monitor is checker side: no torch, gymnasium or learner. The builder (which compiles
candidates) is imported on first use, so a runtime that only reads monitors stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from abfcert.monitor.runtime import REASONS, Monitor, Reading, Readings

if TYPE_CHECKING:
    from abfcert.monitor.make import MonitorBuild, make_monitor, sign_monitor
    from abfcert.monitor.settings import MonitorSettings

_LAZY = {
    "MonitorBuild": "abfcert.monitor.make",
    "make_monitor": "abfcert.monitor.make",
    "sign_monitor": "abfcert.monitor.make",
    "MonitorSettings": "abfcert.monitor.settings",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'abfcert.monitor' has no attribute {name!r}")


__all__ = [
    "REASONS",
    "Monitor",
    "MonitorBuild",
    "MonitorSettings",
    "Reading",
    "Readings",
    "make_monitor",
    "sign_monitor",
]
