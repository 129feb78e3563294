"""Is RK4 at 0.01 s stable for the dynamic bicycle's fast modes (issue 11)?

* Open loop: the lateral (v_y, r) modes from the model's symbolic Jacobian over
  v_x ∈ [6, 14] m/s (δ = 0, κ = 0): eigenvalues, |λΔt|, RK4's amplification |R(λΔt)|.
* Closed loop under the shipped policy: the Jacobian of ẋ = f(x, sat(g(x, κ)), κ) by central
  differences at 2,000 states of rollouts from the initial set; the largest |λΔt|, |R(z)| for
  the decaying modes, and how far |R(z)| is from |e^z| (the exact flow's growth).

Prints a table and writes ``benchmarks/results/dynamic_stability.json``.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "dynamic_stability.json"
POLICY = ROOT / "certificates" / "dynamic" / "policy.json"


def main() -> None:
    from abfcert.learn.instance import DYNAMIC
    from abfcert.learn.policy import controller, load_policy
    from abfcert.learn.rollouts import rollout
    from abfcert.learn.stability import (
        closed_loop_eigenvalues,
        lateral_eigenvalues,
        rk4_amplification,
    )
    from abfcert.learn.tracks import random_tracks

    dt = DYNAMIC.dt
    open_loop = []
    for v in np.linspace(6.0, 14.0, 9):
        lam = lateral_eigenvalues(DYNAMIC, float(v))
        open_loop.append(
            {
                "v_x": float(v),
                "eigenvalues": [float(x) for x in np.sort(lam.real)],
                "max_abs_lambda_dt": float(np.abs(lam).max() * dt),
                "max_rk4_amplification": float(rk4_amplification(lam * dt).max()),
            }
        )
    res: dict[str, object] = {"dt": dt, "open_loop_lateral": open_loop}
    if POLICY.is_file():
        pol = controller(load_policy(POLICY), DYNAMIC)
        rng = np.random.default_rng(0)
        x0 = rng.uniform(DYNAMIC.initial_lo, DYNAMIC.initial_hi, size=(200, 5))
        r = rollout(DYNAMIC, pol, x0, 500, tracks=random_tracks(rng, 200, DYNAMIC.kappa))
        x = r.states[::10][r.alive[::10]]
        x = x[rng.choice(x.shape[0], 2000, replace=False)]
        lam = closed_loop_eigenvalues(DYNAMIC, pol, x)
        z = lam * dt
        amp = rk4_amplification(z)
        res["closed_loop"] = {
            "states": int(x.shape[0]),
            "max_abs_lambda_dt": float(np.abs(z).max()),
            "fastest_decay_per_second": float(-lam.real.min()),
            "max_rk4_amplification_decaying_modes": float(amp[lam.real < 0].max()),
            "share_of_states_with_a_growing_linear_mode": float(
                np.mean((lam.real > 1e-6).any(axis=1))
            ),
            "max_growth_rate_per_second": float(lam.real.max()),
            "max_abs_R_minus_abs_exp": float(np.abs(amp - np.abs(np.exp(z))).max()),
        }
    print("open loop (lateral modes):")
    for row in open_loop:
        print(
            f"  v_x {row['v_x']:5.1f}: λ {row['eigenvalues']}, |λΔt| ≤ {row['max_abs_lambda_dt']:.4f}, "
            f"|R| ≤ {row['max_rk4_amplification']:.4f}"
        )
    if "closed_loop" in res:
        print(f"closed loop: {json.dumps(res['closed_loop'])}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
