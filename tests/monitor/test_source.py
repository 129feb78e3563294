"""What a monitor may be built from: a verified, consistent, interval-mode certificate and the
very candidate it certifies."""

from __future__ import annotations

import json
from typing import Any

import pytest

from abfcert import attest
from abfcert.errors import InputError
from abfcert.monitor.source import open_source
from tests.monitor.conftest import Built


def _resigned(built: Built, edit: Any) -> bytes:
    st = json.loads(
        json.dumps(attest.verify(built.certificate, [built.key.public_key()]).statement)
    )
    edit(st["predicate"])
    return attest.sign(st, built.key)


def test_a_sampled_mode_certificate_is_refused(drift: Built) -> None:
    def edit(p: dict[str, Any]) -> None:
        p["settings"]["mode"] = "sampled"
        p["verdict"]["evidence"] = "estimated"

    with pytest.raises(InputError, match="interval-mode"):
        open_source(_resigned(drift, edit), drift.candidate, [drift.key.public_key()])


def test_an_inconsistent_certificate_is_refused(drift: Built) -> None:
    def edit(p: dict[str, Any]) -> None:
        p["counts"]["inside"] += 1

    with pytest.raises(InputError, match="inconsistent"):
        open_source(_resigned(drift, edit), drift.candidate, [drift.key.public_key()])


def test_decisions_that_do_not_match_their_digest_are_refused(drift: Built) -> None:
    def edit(p: dict[str, Any]) -> None:
        p["decisions"]["sha256"] = "0" * 64

    with pytest.raises(InputError, match="decisions"):
        open_source(_resigned(drift, edit), drift.candidate, [drift.key.public_key()])


def test_an_untrusted_certificate_is_refused(drift: Built) -> None:
    with pytest.raises(InputError, match="does not verify"):
        open_source(drift.certificate, drift.candidate)


def test_the_certified_candidate_is_required(drift: Built, leaky: Built) -> None:
    with pytest.raises(InputError, match="not the certified one"):
        open_source(drift.certificate, leaky.candidate, [drift.key.public_key()])
