"""Certificates and monitors of the planted systems, built once per session."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from abfcert import attest
from abfcert.check.run import check_candidate
from abfcert.check.settings import Settings
from abfcert.monitor import Monitor, MonitorSettings, make_monitor, sign_monitor
from tests.builders import to_bytes
from tests.monitor import systems


@dataclass(frozen=True)
class Built:
    candidate: bytes
    certificate: bytes
    monitor: bytes
    key: Ed25519PrivateKey
    settings: dict[str, object] | None = None

    def open(self) -> Monitor:
        return Monitor.from_bytes(self.monitor, [self.key.public_key()])


def certify(candidate: bytes, key: Ed25519PrivateKey) -> bytes:
    res = check_candidate(candidate, Settings(workers=1))
    return attest.sign(res.statement, key)


def build(
    candidate: bytes, certificate: bytes, key: Ed25519PrivateKey, **settings: object
) -> bytes:
    s = MonitorSettings(**{"steps": 20, "workers": 1, **settings})  # type: ignore[arg-type]
    b = make_monitor(certificate, candidate, s, trusted_keys=[key.public_key()])
    return sign_monitor(b, key)


@pytest.fixture(scope="session")
def key() -> Ed25519PrivateKey:
    return Ed25519PrivateKey.generate()


@pytest.fixture(scope="session")
def certified(key: Ed25519PrivateKey) -> Callable[[str], tuple[bytes, bytes]]:
    cache: dict[str, tuple[bytes, bytes]] = {}

    def get(name: str) -> tuple[bytes, bytes]:
        if name not in cache:
            cand = to_bytes(getattr(systems, name)())
            cache[name] = (cand, certify(cand, key))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def drift(certified: Callable[[str], tuple[bytes, bytes]], key: Ed25519PrivateKey) -> Built:
    cand, cert = certified("drift")
    return Built(cand, cert, build(cand, cert, key, dt=0.05), key)


TIGHT: dict[str, object] = {"grid_refine": (32, 1), "refine_depth": 0}
"""Sub-cells a tenth of a period's motion: little slack, so a shrunk enclosure shows."""


@pytest.fixture(scope="session")
def drift_tight(certified: Callable[[str], tuple[bytes, bytes]], key: Ed25519PrivateKey) -> Built:
    cand, cert = certified("drift")
    return Built(cand, cert, build(cand, cert, key, dt=0.05, **TIGHT), key, TIGHT)


@pytest.fixture(scope="session")
def leaky(certified: Callable[[str], tuple[bytes, bytes]], key: Ed25519PrivateKey) -> Built:
    cand, cert = certified("leaky")
    return Built(cand, cert, build(cand, cert, key, dt=0.05), key)
