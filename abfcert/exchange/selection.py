"""Which cells to export: verify the certificate as ``abfcert verify`` does, then decode its
per-cell decisions and pick the boundary cells of the requested kind.

Only a certificate that verifies (signature over the exact bytes, schema, subject, the
candidate's hash, the internal arithmetic and the decisions digest) is read; its cells are the
candidate's base grid (``Grid.build``, the checker's own edges), so each exported box is
exactly a cell the checker decided.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from abfcert.check.grid import Grid
from abfcert.check.run import decode_decisions
from abfcert.check.verify import verify_certificate
from abfcert.errors import InputError
from abfcert.schema import load_candidate
from abfcert.schema.candidate import Candidate
from abfcert.schema.certificate import Predicate

Which = Literal["undecided", "uncertified", "all"]
KINDS: dict[str, tuple[str, ...]] = {
    "undecided": ("undecided",),
    "uncertified": ("undecided", "violation"),
    "all": ("certified", "undecided", "violation"),  # every boundary cell
}


@dataclass(frozen=True)
class Selection:
    predicate: Predicate
    candidate: Candidate
    grid: Grid
    cells: np.ndarray  # flat indices, increasing
    status: list[str]  # the certificate's decision for each selected cell
    available: int  # cells of the requested kinds before --first
    example_key: bool


def select_cells(
    certificate: bytes,
    candidate: bytes,
    which: Which,
    *,
    pubkey: Any = None,
    first: int | None = None,
) -> Selection:
    """The verified certificate's cells of the kinds ``which`` (the first ``first`` of them)."""
    rep = verify_certificate(certificate, candidate=candidate, pubkey=pubkey)
    if not rep.ok or rep.predicate is None:
        failed = ", ".join(f"{f.name} ({f.detail})" for f in rep.findings if not f.passed)
        raise InputError(f"the certificate does not verify against this candidate: {failed}")
    pred = rep.predicate
    if pred.settings.mode != "interval":
        raise InputError(
            "the certificate was estimated in the sampled mode; VNN-LIB export needs an "
            "interval-mode certificate of the model equations"
        )
    cand = load_candidate(candidate)
    if cand.loop.kind != "continuous":
        raise InputError(
            "the candidate claims the zero-order-hold loop; the exported property "
            "(L_f B of the continuous loop) would not be that claim"
        )
    codes = decode_decisions(pred.decisions, pred.grid.total)
    wanted = [pred.decisions.codes[k] for k in KINDS[which] if k in pred.decisions.codes]
    cells = np.nonzero(np.isin(codes, wanted))[0]
    available = int(cells.size)
    if first is not None:
        cells = cells[:first]
    names = {v: k for k, v in pred.decisions.codes.items()}
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    return Selection(
        pred,
        cand,
        grid,
        cells,
        [names[int(codes[c])] for c in cells],
        available,
        rep.example_key,
    )
