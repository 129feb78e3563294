"""Test-wide settings: hypothesis runs derandomised, so CI results are reproducible (a failure
seen once is seen again, with the same example); explore with HYPOTHESIS_PROFILE=explore."""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_terminal_summary(terminalreporter, exitstatus, config):  # type: ignore[no-untyped-def]
    """Say plainly what was skipped and how to run it (the README's test command runs every
    test; the simulator and browser tests need system packages that `.ci/run` installs)."""
    skipped = terminalreporter.stats.get("skipped", [])
    if not skipped:
        return
    reasons: dict[str, int] = {}
    for rep in skipped:
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        reasons[reason.removeprefix("Skipped: ")] = reasons.get(reason, 0) + 1
    terminalreporter.write_sep("-", f"{len(skipped)} tests skipped")
    for reason, n in sorted(reasons.items(), key=lambda kv: -kv[1]):
        terminalreporter.write_line(f"{n:4d}  {reason}")
    terminalreporter.write_line(
        "      to run them all: sudo bash .ci/torcs-setup && sudo bash .ci/browser-setup "
        "(what .ci/run does before the tests)"
    )
