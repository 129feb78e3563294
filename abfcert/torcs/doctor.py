"""``abfcert torcs doctor``: what is present, what is missing, and how to fix it."""

from __future__ import annotations

import importlib.util
import shutil
from dataclasses import dataclass

from abfcert.torcs.paths import find_system, layout, robot_sources
from abfcert.torcs.setup import APT_PACKAGES, _manifest, package_version, source_digest


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    detail: str
    required: bool = True


def diagnose(*, launch: bool = True) -> list[Check]:
    """Every check, in the order setup would fix them."""
    where = layout()
    checks: list[Check] = []
    for p in APT_PACKAGES:
        v = package_version(p)
        checks.append(Check(f"package {p}", v is not None, v or "missing: abfcert torcs setup"))
    system = find_system()
    checks.append(
        Check(
            "torcs-bin",
            system is not None,
            str(system.binary) if system else "not found under /usr/lib/*/torcs",
        )
    )
    src_version = package_version("torcs", "source:Version")
    headers = where.headers / src_version if src_version else None
    have_headers = headers is not None and (headers / "COMPLETE").is_file()
    checks.append(
        Check(
            "TORCS headers",
            have_headers,
            str(headers) if have_headers else "missing: abfcert torcs setup",
        )
    )
    src = robot_sources()
    checks.append(Check("robot sources", src is not None, str(src) if src else "not shipped"))
    built = where.robot_so.is_file()
    current = (
        built and src is not None and _manifest(where).get("source_sha256") == source_digest(src)
    )
    detail = str(where.robot_so) if current else ("out of date" if built else "not built")
    checks.append(
        Check("robot module", current, detail + ("" if current else ": abfcert torcs setup"))
    )
    for mod, why in (
        ("gymnasium", "the env"),
        ("torch", "training"),
        ("stable_baselines3", "training"),
    ):
        found = importlib.util.find_spec(mod) is not None
        checks.append(
            Check(
                f"python {mod}",
                found,
                "present" if found else f"missing (for {why})",
                required=False,
            )
        )
    checks.append(
        Check("tar", shutil.which("tar") is not None, "used to extract the headers", required=False)
    )
    if launch and all(c.ok for c in checks if c.required):
        checks.append(_launch_check())
    return checks


def _launch_check() -> Check:
    from abfcert.torcs import protocol as P
    from abfcert.torcs.bridge import Session
    from abfcert.torcs.errors import TorcsError

    try:
        with Session() as s:
            a = s.state[P.S["substeps"]]
            b = s.step(0.0, 0.0)[P.S["substeps"]]
            reset = "on" if s.reset_supported else "OFF (struct layout guard failed)"
        return Check(
            "test race", b - a == 10, f"lock step {b - a:g} x 2 ms; in-process reset {reset}"
        )
    except TorcsError as e:
        return Check("test race", False, e.one_line())


def render(checks: list[Check]) -> str:
    width = max(len(c.name) for c in checks)
    lines = []
    for c in checks:
        mark = "ok  " if c.ok else ("MISS" if c.required else "warn")
        lines.append(f"{mark}  {c.name:<{width}}  {c.detail}")
    missing = sum(1 for c in checks if c.required and not c.ok)
    lines.append(
        "all required parts present" if not missing else f"{missing} required part(s) missing"
    )
    return "\n".join(lines)
