"""Stanley's front-axle path-tracking law, with a proportional speed loop, as a policy and as
the candidate's analytic controller block (the checker bounds the very same expressions).

Steering (Hoffmann et al. 2007, Thrun et al. 2006), with ``x_f`` the distance from the model's
reference point to the front axle (L for the kinematic model's rear-axle reference, l_f for
the dynamic model's centre of gravity) and ``d_f = d_e + x_f sin θ_e`` the front axle's
cross-track error::

    δ = δ_ff − θ_e − atan(k d_f / (k_soft + v)),   δ_ff = atan(L κ) (feed-forward) or 0

and the speed loop ``a = −k_v (v − v*)``; both are then saturated to the actuator box (as
the environment clips and the checker saturates). On the kinematic model near the path
(small angles) ``ḋ_f ≈ −k d_f·v/(k_soft + v)``, so ``k`` is the lateral convergence rate in
1/s at speed; the feed-forward ``atan(L κ)`` is the steady-state steering of an arc of
curvature κ, without it a constant κ leaves a cross-track offset. The law reads κ only with
the feed-forward.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from abfcert.learn.instance import KAPPA, Instance


@dataclass(frozen=True)
class StanleyGains:
    """``k`` (1/s), ``k_soft`` (m/s, keeps the law finite and gentle at low speed),
    ``k_v`` (1/s) and whether the curvature feed-forward is on."""

    k: float = 1.0
    k_soft: float = 1.0
    k_v: float = 1.0
    feedforward: bool = True


def front_axle(instance: Instance) -> float:
    """Distance from the model's reference point to the front axle (m)."""
    p = dict(instance.parameters)
    return float(p["l_f"] if "l_f" in p else p["L"])


@dataclass(frozen=True)
class Stanley:
    """The law over the instance's full states (``policy(x, κ)`` for rollouts)."""

    instance: Instance
    gains: StanleyGains = StanleyGains()

    @property
    def name(self) -> str:
        return "stanley" if self.gains.feedforward else "stanley_noff"

    def __call__(self, x: np.ndarray, kappa: np.ndarray | None = None) -> np.ndarray:
        inst, g = self.instance, self.gains
        x = np.atleast_2d(x)
        d, th, v = x[:, 0], x[:, 1], x[:, inst.speed_column]
        x_f, wheelbase = front_axle(inst), float(dict(inst.parameters)["L"])
        d_f = d + x_f * np.sin(th)
        delta = -th - np.arctan(g.k * d_f / (g.k_soft + v))
        if g.feedforward:
            if kappa is None:
                raise ValueError("the feed-forward reads the curvature: pass kappa")
            k = np.broadcast_to(np.asarray(kappa, dtype=np.float64).reshape(-1), d.shape)
            delta = delta + np.arctan(wheelbase * k)
        a = -g.k_v * (v - inst.target_speed)
        u = np.stack([a, delta], axis=1)
        return np.clip(u, inst.action_low, inst.action_high)  # type: ignore[no-any-return]


def stanley_block(instance: Instance, gains: StanleyGains = StanleyGains()) -> dict[str, Any]:
    """The candidate's ``controller`` block: the same law as expressions over the states and κ
    (the checker parses them with its restricted language and saturates the result)."""
    v = instance.speed
    steer = f"-theta_e - atan(k_cte*(d_e + x_front*sin(theta_e))/(k_soft + {v}))"
    if gains.feedforward:
        steer = f"atan(wheelbase*{KAPPA}) " + steer.replace("-theta_e", "- theta_e", 1)
    return {
        "kind": "analytic",
        "name": "stanley" + ("" if gains.feedforward else " (no curvature feed-forward)"),
        "laws": {"a": f"-k_speed*({v} - v_target)", "delta": steer},
        "parameters": {
            "k_cte": gains.k,
            "k_soft": gains.k_soft,
            "k_speed": gains.k_v,
            "v_target": instance.target_speed,
            "x_front": front_axle(instance),
            **({"wheelbase": float(dict(instance.parameters)["L"])} if gains.feedforward else {}),
        },
    }
