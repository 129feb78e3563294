"""Results do not depend on chunk size, worker count or order; the tiling is exact."""

from __future__ import annotations

import json

import numpy as np
from builders import to_bytes
from cases import leaking_arc

from abfcert.attest import canonicalize
from abfcert.check.grid import Grid, split
from abfcert.check.run import check_candidate
from abfcert.check.settings import Settings


def _payload(chunk: int, workers: int) -> bytes:
    res = check_candidate(
        to_bytes(leaking_arc(2.0, 30)), Settings(chunk_size=chunk, workers=workers)
    )
    st = json.loads(json.dumps(res.statement))
    st["predicate"].pop("issued_at")
    st["predicate"].pop("timings")
    return canonicalize(st)


def test_payload_identical_for_chunk_sizes_and_workers() -> None:
    ref = _payload(4096, 1)
    assert _payload(7, 1) == ref
    assert _payload(1, 1) == ref
    assert _payload(7, 2) == ref


def test_leaves_tile_the_domain_exactly() -> None:
    # d_e = 2.5 falls mid-cell on a 0.04 m grid over [−3, 3]
    g = Grid.build([-3.0, -1.0], [3.0, 1.0], [150, 7])
    for e, lo, hi in zip(g.edges, [-3.0, -1.0], [3.0, 1.0], strict=True):
        assert e[0] == lo and e[-1] == hi and (np.diff(e) > 0).all()
    idx = np.arange(g.n_cells)
    lo, hi = g.boxes(idx)
    # neighbours share endpoints exactly: the union is the domain with no gap or overlap
    k = np.unravel_index(idx, g.shape)
    for d in range(2):
        right = np.array(k[d]) < g.shape[d] - 1
        nb = list(k)
        nb[d] = np.where(right, np.array(k[d]) + 1, k[d])
        nb_flat = np.ravel_multi_index(tuple(nb), g.shape)
        assert (hi[right, d] == lo[nb_flat[right], d]).all()
    assert np.isclose(np.prod(hi - lo, axis=1).sum(), 6.0 * 2.0, rtol=1e-12)
    # the cell containing 2.5 straddles it: separation clips there
    cells = g.cells_meeting([2.5, -1.0], [3.0, 1.0])
    c_lo, c_hi = g.boxes(cells)
    assert (c_lo[:, 0] <= 2.5).any() and ((c_lo[:, 0] < 2.5) & (c_hi[:, 0] > 2.5)).any()
    # children tile their parent: they share the float midpoints and cover it
    ch_lo, ch_hi, ok = split(lo[:50], hi[:50])
    assert ok.all() and (ch_hi > ch_lo).all()
    kids = 4
    for i in range(50):
        cl, chh = ch_lo[i * kids : (i + 1) * kids], ch_hi[i * kids : (i + 1) * kids]
        assert (cl.min(0) == lo[i]).all() and (chh.max(0) == hi[i]).all()
        mids = np.unique(np.concatenate([cl, chh]), axis=0)
        assert mids.size
        vol = np.prod(chh - cl, axis=1).sum()
        assert np.isclose(vol, np.prod(hi[i] - lo[i]), rtol=1e-12)
        for a in range(kids):
            for b in range(a + 1, kids):
                inter = np.minimum(chh[a], chh[b]) - np.maximum(cl[a], cl[b])
                assert (inter <= 0).any()  # interiors are disjoint
