"""The exact grid tools: summed-area counts, footprints (closed and strict), the sub-cell mesh."""

from __future__ import annotations

import numpy as np
import pytest

from abfcert.check.grid import Grid
from abfcert.errors import InputError
from abfcert.monitor.counting import box_counts, summed_area
from abfcert.monitor.footprint import footprint
from abfcert.monitor.mesh import Mesh, edges_digest, fine_edges


@pytest.mark.parametrize("shape", [(7,), (5, 6), (4, 3, 5)])
def test_box_counts_match_brute_force(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(len(shape))
    mask = rng.random(shape) < 0.3
    table = summed_area(mask)
    a = rng.integers(0, shape, size=(200, len(shape)))
    b = rng.integers(0, shape, size=(200, len(shape)))
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    got = box_counts(table, lo.astype(np.int32), hi.astype(np.int32))
    for k in range(200):
        sl = tuple(slice(int(x), int(y) + 1) for x, y in zip(lo[k], hi[k], strict=True))
        assert got[k] == mask[sl].sum()


def _meets(e: np.ndarray, a: float, b: float, strict: bool) -> list[int]:
    if strict and a < b:
        return [k for k in range(len(e) - 1) if e[k] < b and e[k + 1] > a]
    return [k for k in range(len(e) - 1) if e[k] <= b and e[k + 1] >= a]


@pytest.mark.parametrize("strict", [False, True])
def test_footprints_match_brute_force(strict: bool) -> None:
    g = Grid.build([-1.0, 0.0], [1.0, 3.0], [8, 5])
    rng = np.random.default_rng(3)
    edges = np.concatenate(g.edges)
    pts = np.concatenate([rng.uniform(-1.5, 3.5, 300), rng.choice(edges, 300)])
    lo = rng.choice(pts, (400, 2))
    hi = lo + rng.choice([0.0, 0.1, 0.5, 2.0], (400, 2)) * rng.random((400, 2))
    hi = np.where(rng.random((400, 2)) < 0.2, lo, hi)  # degenerate sides
    fp = footprint(g, lo, hi, strict=strict)
    for k in range(400):
        leaves = any(lo[k, i] < g.edges[i][0] or hi[k, i] > g.edges[i][-1] for i in range(2))
        assert fp.leaves[k] == leaves
        if leaves:
            continue
        for i in range(2):
            cells = _meets(g.edges[i], lo[k, i], hi[k, i], strict)
            assert (fp.k_lo[k, i], fp.k_hi[k, i]) == (cells[0], cells[-1])


def test_every_point_of_a_box_lies_in_a_cell_of_its_strict_footprint() -> None:
    g = Grid.build([0.0], [1.0], [10])
    e = g.edges[0]
    lo, hi = np.array([[e[2]]]), np.array([[e[5]]])  # exactly cells 2…4, touching 1 and 5
    fp = footprint(g, lo, hi, strict=True)
    assert (fp.k_lo[0, 0], fp.k_hi[0, 0]) == (2, 4)
    closed = footprint(g, lo, hi)
    assert (closed.k_lo[0, 0], closed.k_hi[0, 0]) == (1, 5)


def test_nan_and_inverted_boxes_leave() -> None:
    g = Grid.build([0.0], [1.0], [4])
    fp = footprint(g, np.array([[np.nan], [0.6]]), np.array([[0.5], [0.4]]))
    assert fp.leaves.all()


def test_fine_edges_keep_the_coarse_edges_and_tile_them() -> None:
    g = Grid.build([-3.0, 24.0], [3.0, 36.0], [150, 33])
    m = Mesh.build(g, (3, 16))
    for e, f, r in zip(g.edges, m.fine.edges, (3, 16), strict=True):
        assert (f[::r] == e).all() and (np.diff(f) > 0).all()
    assert m.fine.shape == (450, 528)


def test_upsample_and_children_agree() -> None:
    g = Grid.build([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [3, 4, 2])
    m = Mesh.build(g, (2, 1, 3))
    values = np.arange(g.n_cells)
    fine_values = m.upsample(values)
    flat, parent = m.children(np.array([0, 5, 23]))
    assert (fine_values[flat] == np.array([0, 5, 23])[parent]).all()
    assert flat.size == 3 * 6 and np.unique(flat).size == flat.size
    # the children tile the parent exactly
    lo, hi = m.fine.boxes(flat[parent == 1])
    p_lo, p_hi = g.boxes(np.array([5]))
    assert (lo.min(axis=0) == p_lo[0]).all() and (hi.max(axis=0) == p_hi[0]).all()
    vol = np.prod(hi - lo, axis=1).sum()
    assert vol == pytest.approx(np.prod(p_hi - p_lo))


def test_edges_digest_is_stable_and_sensitive() -> None:
    g = Grid.build([0.0], [1.0], [10])
    assert edges_digest(g) == edges_digest(Grid.build([0.0], [1.0], [10]))
    assert edges_digest(g) != edges_digest(Mesh.build(g, (2,)).fine)


def test_a_refinement_finer_than_floats_is_refused() -> None:
    e = np.array([1.0, np.nextafter(1.0, 2.0), 2.0])
    with pytest.raises(InputError, match="too fine"):
        fine_edges(e, 4)
