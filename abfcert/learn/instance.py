"""The fixed instances: one description of each certified closed loop, read by the environment,
the sampler, the trainer, the exporter and the candidate builder.

An :class:`Instance` names a built-in model with its parameters, its states and which of them
the barrier reads (the *observed* dimensions; the others are *hidden*), the barrier's domain
and grid over the observed dimensions, the full-state box outside of which the environment
terminates, the controls and the curvature interval, the unsafe and initial sets, the policy's
inputs, the target speed and the integrator step. Changing any of it changes the problem.

:data:`KINEMATIC` (issue 4; the dataclass defaults): kinematic bicycle, L = 2.9 m; domain
d_e ∈ [−3, 3] m, θ_e ∈ [−1, 1] rad, v ∈ [24, 36] m/s on a 150 × 150 × 33 grid, all states
observed; κ ∈ [−0.01, 0.01] 1/m a disturbance the policy does not observe; controls
a ∈ [−3, 3] m/s², δ ∈ [−0.5, 0.5] rad; unsafe |d_e| ≥ 2.5 m; initial set
[−1, 1] × [−0.2, 0.2] × [28, 32]; target speed 30 m/s; RK4 at 0.01 s.

:data:`DYNAMIC` (issue 11): dynamic bicycle with lateral slip (L = 4.35 m, m = 1600 kg,
I_z = 7500 kg m², l_f = l_r = 2.175 m, c_f = c_r = 2·10⁴ N/rad), state (d_e, θ_e, v_x, v_y, r);
the barrier reads (d_e, θ_e) on [−3, 3] × [−1, 1] with a 150 × 150 grid, (v_x, v_y, r) are
hidden; the environment terminates off the road (|d_e| ≥ 2.5), off the observed domain or when
v_x leaves [6, 14] m/s (the slip angles are singular at v_x = 0); κ ∈ [−0.02, 0.02] 1/m; the
same controls; initial set d_e ∈ [−1, 1], θ_e ∈ [−0.2, 0.2] with v_x ∈ [9, 11],
v_y ∈ [−0.2, 0.2], r ∈ [−0.1, 0.1]; the policy observes (d_e, θ_e, v_x − 10, v_y, r) and the
current curvature κ (the same κ that f reads, held over each step); RK4 at 0.01 s.

:data:`DYNAMIC5` (issue 13): the same closed loop (model, policy, controls, κ interval, unsafe
and initial sets), the barrier over the full state: domain d_e ∈ [−3, 3] m, θ_e ∈ [−1, 1] rad,
v_x ∈ [6, 14] m/s, v_y ∈ [−3, 3] m/s, r ∈ [−1.5, 1.5] rad/s (v_y and r widened from the issue's
[−2, 2] and [−1, 1]: the closed loop needs it for the enclosure) on a 24 × 16 × 8 × 12 × 12
grid; nothing hidden, so the environment terminates off the road or outside that box.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from abfcert.systems.models import ModelSpec, get_model

STATES = ("d_e", "theta_e", "v")
CONTROLS = ("a", "delta")
KAPPA = "kappa"


@dataclass(frozen=True)
class Instance:
    """Everything fixed about the certified closed loop (defaults: the kinematic row)."""

    name: str = "kinematic"
    model_name: str = "kinematic_bicycle"
    parameters: tuple[tuple[str, float], ...] = (("L", 2.9),)
    states: tuple[str, ...] = STATES
    units: tuple[str, ...] = ("m", "rad", "m/s")
    dims: tuple[str, ...] = STATES  # the barrier's (observed) dimensions, in state order
    domain_lo: tuple[float, ...] = (-3.0, -1.0, 24.0)
    domain_hi: tuple[float, ...] = (3.0, 1.0, 36.0)
    grid: tuple[int, ...] = (150, 150, 33)
    # the full-state box the environment terminates outside of (None: the domain itself,
    # which needs every state observed)
    bounds_lo: tuple[float, ...] | None = None
    bounds_hi: tuple[float, ...] | None = None
    kappa: tuple[float, float] = (-0.01, 0.01)
    accel: tuple[float, float] = (-3.0, 3.0)
    steer: tuple[float, float] = (-0.5, 0.5)
    unsafe_d: float = 2.5
    initial_lo: tuple[float, ...] = (-1.0, -0.2, 28.0)  # over all states
    initial_hi: tuple[float, ...] = (1.0, 0.2, 32.0)
    target_speed: float = 30.0
    speed: str = "v"  # the longitudinal speed state (the policy reads it minus the target)
    dt: float = 0.01
    policy_inputs: tuple[str, ...] = STATES  # states, or "kappa" for the current curvature

    def model(self) -> ModelSpec:
        return get_model(self.model_name, dict(self.parameters))

    # ---------------------------------------------------------------- dimensions
    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def obs_columns(self) -> tuple[int, ...]:
        """Column of each observed (barrier) dimension in the state vector."""
        return tuple(self.states.index(d) for d in self.dims)

    @property
    def hidden(self) -> tuple[str, ...]:
        """States the barrier does not read (in state order)."""
        return tuple(s for s in self.states if s not in self.dims)

    @property
    def hidden_columns(self) -> tuple[int, ...]:
        return tuple(self.states.index(h) for h in self.hidden)

    @property
    def speed_column(self) -> int:
        return self.states.index(self.speed)

    def reference(self) -> np.ndarray:
        """The reference full state: on the path (zero errors, every other state 0) at the
        target speed — where the MPC linearises and the figures slice the barrier."""
        x = np.zeros(self.n_states)
        x[self.speed_column] = self.target_speed
        return x

    @property
    def d_column(self) -> int:
        return self.states.index("d_e")

    @property
    def variables(self) -> tuple[str, ...]:
        """What a controller may read: the states, then the curvature."""
        return (*self.states, KAPPA)

    @property
    def reads_kappa(self) -> bool:
        return KAPPA in self.policy_inputs

    def policy_offsets(self) -> tuple[float, ...]:
        """The offset subtracted from each policy input (the target speed from the speed)."""
        return tuple(self.target_speed if s == self.speed else 0.0 for s in self.policy_inputs)

    def observe(self, x: np.ndarray) -> np.ndarray:
        """The barrier's view of full states: their observed columns."""
        return x[..., list(self.obs_columns)]  # type: ignore[no-any-return]

    # ---------------------------------------------------------------- boxes
    @property
    def action_low(self) -> np.ndarray:
        """Action vector order is the model's control order ``(a, delta)``."""
        return np.array([self.accel[0], self.steer[0]])

    @property
    def action_high(self) -> np.ndarray:
        return np.array([self.accel[1], self.steer[1]])

    @property
    def lo(self) -> np.ndarray:
        """The barrier's domain (observed dimensions)."""
        return np.array(self.domain_lo)

    @property
    def hi(self) -> np.ndarray:
        return np.array(self.domain_hi)

    @property
    def state_lo(self) -> np.ndarray:
        """The full-state box (the domain when every state is observed)."""
        return np.array(self.domain_lo if self.bounds_lo is None else self.bounds_lo)

    @property
    def state_hi(self) -> np.ndarray:
        return np.array(self.domain_hi if self.bounds_hi is None else self.bounds_hi)

    def in_domain(self, x: np.ndarray) -> np.ndarray:
        """Rows of full states ``x`` inside the closed full-state box."""
        return np.all((x >= self.state_lo) & (x <= self.state_hi), axis=-1)  # type: ignore[no-any-return]

    def unsafe(self, x: np.ndarray) -> np.ndarray:
        """Rows with ``|d_e| ≥ 2.5`` (the two unsafe boxes)."""
        return np.abs(x[..., self.d_column]) >= self.unsafe_d  # type: ignore[no-any-return]

    def arc_rate(self, x: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        """ṡ, the speed of the vehicle's projection on the path (rows of full states)."""
        from abfcert.learn.tracks import arc_rate

        v_y = x[:, self.states.index("v_y")] if "v_y" in self.states else None
        return arc_rate(x[:, 0], x[:, 1], x[:, self.speed_column], kappa, v_y)

    # ---------------------------------------------------------------- candidate blocks
    def system_block(self) -> dict[str, Any]:
        """The candidate's system: the exact built-in equations and parameters, embedded."""
        m = self.model()
        seen = (
            "path curvature; the policy reads this same κ (the curvature at its position, held "
            "over each step)"
            if self.reads_kappa
            else "path curvature (not observed by the policy)"
        )
        return {
            "model": m.name,
            "states": list(m.states),
            "controls": [
                {"name": "a", "lo": self.accel[0], "hi": self.accel[1], "unit": "m/s^2"},
                {"name": "delta", "lo": self.steer[0], "hi": self.steer[1], "unit": "rad"},
            ],
            "disturbances": [
                {
                    "name": KAPPA,
                    "lo": self.kappa[0],
                    "hi": self.kappa[1],
                    "unit": "1/m",
                    "description": seen,
                }
            ],
            "parameters": dict(m.parameters),
            "equations": dict(m.equations),
            "units": dict(zip(self.states, self.units, strict=True)),
        }

    def sets_block(self) -> dict[str, Any]:
        """Domain, grid, unsafe and initial boxes of the candidate (observed dimensions)."""
        d = self.dims.index("d_e")
        d_lo, d_hi = self.domain_lo[d], self.domain_hi[d]
        cols = list(self.obs_columns)
        return {
            "domain": {
                "dims": list(self.dims),
                "lo": list(self.domain_lo),
                "hi": list(self.domain_hi),
            },
            "grid": {"cells": list(self.grid)},
            "unsafe": [
                {"dims": ["d_e"], "lo": [self.unsafe_d], "hi": [d_hi]},
                {"dims": ["d_e"], "lo": [d_lo], "hi": [-self.unsafe_d]},
            ],
            "initial": [
                {
                    "dims": list(self.dims),
                    "lo": [self.initial_lo[c] for c in cols],
                    "hi": [self.initial_hi[c] for c in cols],
                }
            ],
        }


KINEMATIC = Instance()

DYNAMIC = Instance(
    name="dynamic",
    model_name="dynamic_bicycle",
    parameters=(
        ("L", 4.35),
        ("m", 1600.0),
        ("I_z", 7500.0),
        ("l_f", 2.175),
        ("l_r", 2.175),
        ("c_f", 2e4),
        ("c_r", 2e4),
    ),
    states=("d_e", "theta_e", "v_x", "v_y", "r"),
    units=("m", "rad", "m/s", "m/s", "rad/s"),
    dims=("d_e", "theta_e"),
    domain_lo=(-3.0, -1.0),
    domain_hi=(3.0, 1.0),
    grid=(150, 150),
    # v_y and r are not bounded by the problem (the issue terminates on d_e and v_x only)
    bounds_lo=(-3.0, -1.0, 6.0, -np.inf, -np.inf),
    bounds_hi=(3.0, 1.0, 14.0, np.inf, np.inf),
    kappa=(-0.02, 0.02),
    initial_lo=(-1.0, -0.2, 9.0, -0.2, -0.1),
    initial_hi=(1.0, 0.2, 11.0, 0.2, 0.1),
    target_speed=10.0,
    speed="v_x",
    policy_inputs=("d_e", "theta_e", "v_x", "v_y", "r", KAPPA),
)


@dataclass(frozen=True)
class BlackBoxInstance(Instance):
    """A closed loop known only through a simulator's transitions (TORCS): no built-in model.

    The candidate must still embed equations (the schema always does, and the interval mode
    would read them); a black box embeds a *nominal* model under ``model: custom`` — the
    dynamic bicycle with the simulator's command scaling — which the sampled estimate never
    evaluates (its f̂ comes from the transitions only) and which is not the simulator's physics.
    The controls are the simulator's commands; ``curvatures`` are the disturbances the policy
    reads (here and ahead on the centre line), all ranged over the same interval ``kappa``.
    """

    controls: tuple[tuple[str, float, float, str], ...] = ()
    curvatures: tuple[str, ...] = (KAPPA,)
    nominal_parameters: tuple[tuple[str, float], ...] = ()
    nominal_substitutions: tuple[tuple[str, str], ...] = ()  # model control -> expression
    simulator: str = ""

    def model(self) -> ModelSpec:
        raise TypeError(f"{self.name} is a black box: it has no built-in model")

    @property
    def variables(self) -> tuple[str, ...]:
        return (*self.states, *self.curvatures)

    @property
    def reads_kappa(self) -> bool:
        return any(k in self.policy_inputs for k in self.curvatures)

    @property
    def action_low(self) -> np.ndarray:
        return np.array([c[1] for c in self.controls])

    @property
    def action_high(self) -> np.ndarray:
        return np.array([c[2] for c in self.controls])

    def nominal_equations(self) -> dict[str, str]:
        """The dynamic bicycle's equations with its controls replaced by the commands."""
        import re

        from abfcert.systems.models import DYNAMIC_EQUATIONS

        out = {}
        for state, eq in DYNAMIC_EQUATIONS.items():
            for name, expr in self.nominal_substitutions:
                eq = re.sub(rf"\b{name}\b", f"({expr})", eq)
            out[state] = eq
        return out

    def system_block(self) -> dict[str, Any]:
        lo, hi = self.kappa
        return {
            "model": "custom",
            "states": list(self.states),
            "controls": [{"name": n, "lo": a, "hi": b, "unit": u} for n, a, b, u in self.controls],
            "disturbances": [
                {
                    "name": k,
                    "lo": lo,
                    "hi": hi,
                    "unit": "1/m",
                    "description": f"centre-line curvature{'' if k == KAPPA else ' ' + k.split('_')[1] + ' m ahead'} "
                    f"as {self.simulator} reports it (the policy reads it)",
                }
                for k in self.curvatures
            ],
            "parameters": dict(self.nominal_parameters),
            "equations": self.nominal_equations(),
            "units": dict(zip(self.states, self.units, strict=True)),
        }


# g-track-1 (TORCS 1.3.7): 15 m wide everywhere, length 2057.6 m; car1-trb1 1.94 m wide,
# steer lock 0.3665 rad (all read from the simulator and the car's XML)
TORCS_HALF_WIDTH = 7.5
TORCS_CAR_HALF_WIDTH = 0.97
TORCS_DOMAIN_MARGIN = 0.25
TORCS_STEER_LOCK = 0.36651915311813354

TORCS = BlackBoxInstance(
    name="torcs",
    model_name="custom",
    parameters=(),
    states=("d_e", "theta_e", "v_x", "v_y", "r"),
    units=("m", "rad", "m/s", "m/s", "rad/s"),
    dims=("d_e", "theta_e"),
    domain_lo=(-(TORCS_HALF_WIDTH - TORCS_DOMAIN_MARGIN), -1.0),
    domain_hi=(TORCS_HALF_WIDTH - TORCS_DOMAIN_MARGIN, 1.0),
    grid=(150, 150),
    bounds_lo=(-(TORCS_HALF_WIDTH - TORCS_DOMAIN_MARGIN), -1.0, -np.inf, -np.inf, -np.inf),
    bounds_hi=(TORCS_HALF_WIDTH - TORCS_DOMAIN_MARGIN, 1.0, np.inf, np.inf, np.inf),
    # the centre line's curvature over the whole lap (1 m steps): straights, R = 200 m left
    # (-0.005) and R = 60 m right turns (+1/60); see abfcert.torcs.barrier.track_curvature
    kappa=(-0.005, 0.016666666666666666),
    accel=(-1.0, 1.0),
    steer=(-1.0, 1.0),
    unsafe_d=TORCS_HALF_WIDTH - TORCS_CAR_HALF_WIDTH,
    # replaced by the box of the policy's own laps (abfcert.torcs.barrier.initial_box)
    initial_lo=(-0.1, -0.02, 19.0, -0.1, -0.05),
    initial_hi=(0.1, 0.02, 21.0, 0.1, 0.05),
    target_speed=20.0,
    speed="v_x",
    dt=0.02,
    policy_inputs=("d_e", "theta_e", "v_x", "v_y", "r", KAPPA, "kappa_10", "kappa_20"),
    controls=(("steer", -1.0, 1.0, "steer lock"), ("accel", -1.0, 1.0, "pedal")),
    curvatures=(KAPPA, "kappa_10", "kappa_20"),
    # nominal only: the dynamic bicycle's parameters, δ = lock · steer, a = 5 m/s² · accel
    nominal_parameters=(
        ("m", 1600.0),
        ("I_z", 7500.0),
        ("l_f", 2.175),
        ("l_r", 2.175),
        ("c_f", 2e4),
        ("c_r", 2e4),
        ("steer_lock", TORCS_STEER_LOCK),
        ("a_max", 5.0),
    ),
    nominal_substitutions=(("delta", "steer_lock*steer"), ("a", "a_max*accel")),
    simulator="TORCS 1.3.7 g-track-1",
)


DYNAMIC5 = replace(
    DYNAMIC,
    name="dynamic5",
    dims=DYNAMIC.states,
    # v_y and r widened from the issue's [−2, 2] and [−1, 1] (same cell widths): the safe
    # rollouts reach |v_y| = 1.57, |r| = 0.79, and a round-0 barrier's {B ≥ 0} met the v_y and
    # r faces on 1.3–1.9 % of their area (enclosure); widened to ±3 and ±1.5, 0–0.16 %
    # (benchmarks/results/dynamic5.json). v_y then to ±4: after 30 rounds {B ≥ 0} still met the
    # v_y = ±3 faces (B ≥ 0 proved on 149 cells there); at ±4 enclosure is proved
    # (certificates/dynamic-5d/README.md)
    domain_lo=(-3.0, -1.0, 6.0, -4.0, -1.5),
    domain_hi=(3.0, 1.0, 14.0, 4.0, 1.5),
    grid=(24, 16, 8, 16, 12),
    bounds_lo=None,
    bounds_hi=None,
)

INSTANCES = {"kinematic": KINEMATIC, "dynamic": DYNAMIC, "dynamic5": DYNAMIC5, "torcs": TORCS}
