"""The allocator setting changes where scratch memory comes from, never a computed bound."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent(
    """
    import numpy as np
    from abfcert.interval.allocator import keep_freed_memory
    from abfcert.interval.mlp import build_network, value_and_jacobian_bounds

    rng = np.random.default_rng(3)
    net = build_network(
        [(rng.normal(0, 2, (256, 3)), rng.normal(0, 1, 256), "tanh"),
         (rng.normal(0, 0.1, (1, 256)), np.zeros(1), "identity")]
    )
    lo = rng.uniform(-1, 1, (256, 3)); hi = lo + 0.01
    if {tune}:
        assert keep_freed_memory() and keep_freed_memory()  # applies, and is idempotent
    out = value_and_jacobian_bounds(net, lo, hi)
    print("".join(a.tobytes().hex() for a in out))
    """
)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")
def test_bounds_bit_identical_with_and_without_the_allocator_setting() -> None:
    outs = [
        subprocess.run(
            [sys.executable, "-c", SCRIPT.format(tune=tune)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        for tune in (False, True)
    ]
    assert outs[0] and outs[0] == outs[1]
