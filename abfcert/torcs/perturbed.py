"""Laps with legal perturbations: the paper's way of spreading TORCS data without resets.

TORCS cannot be reset at will in the paper's setting, so safe states beyond the policy's own
narrow tube are reached the way a driver could: each run starts at a grid position (at rest on
the centre line), the policy drives ``transient`` steps alone (the start from rest), then
bursts of noisy commands — the policy's action plus an Ornstein–Uhlenbeck offset on steering
and throttle for a random ``burst`` steps — alternate with ``recover`` steps of the policy
alone (``kind="ou"``). With ``kind="offset"`` a burst instead hands the policy a shifted
path: it reads ``d_e − d*(t)``, with ``d*`` moving at a random lateral speed towards a random
offset and held there, so that the car is carried off the centre line (and, while ``d*``
moves, to a heading error) the way a lane change would, with its yaw rate and slip what the
policy's own driving gives them, not what a noise burst leaves; the policy then reads the true
path again and brings the car back. Every 20 ms step is recorded with its phase, and with the
path state after its first 2 ms physics step (``fine_state``, a 2 ms transition under the
step's command). Only the policy's own steps are transitions of the certified closed loop
``ẋ = f(x, π(x))``; the bursts only carry the car to where the policy's steps start. A run
ends after ``steps`` steps, off the track, or when the car has lost control (|θ_e| >
``max_theta``, or v_x < ``min_speed`` once the start transient is over or once the car had
reached that speed: a spun or stalled car, whose steps are no longer path tracking).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from abfcert.schema.transitions import TransitionSet
from abfcert.torcs import protocol as P
from abfcert.torcs.bridge import Session, Timeouts
from abfcert.torcs.evaluate import policy_actor
from abfcert.torcs.observe import FINE_DT, FINE_INDEX, PATH_INDEX, PATH_STATES, commands
from abfcert.torcs.policy import MlpPolicy
from abfcert.torcs.race import Race, grid_starts

S = P.S
DT = 0.02
CURVATURES = ("kappa", "kappa_10", "kappa_20")
"""The curvatures the policy reads (the candidate's disturbances)."""
POLICY, NOISE, TRANSIENT = 0, 1, 2
"""Phases of a recorded step: the policy after a burst, a burst (noise or lane change), the start
transient."""


@dataclass(frozen=True)
class PerturbConfig:
    starts: int = 16  # grid positions spread over the lap (one run each)
    steps: int = 6000  # 20 ms steps per run at most (2 min)
    transient: int = 500  # the policy alone first (10 s: the start from rest)
    burst: tuple[int, int] = (25, 100)  # noisy steps per burst, drawn uniformly
    recover: int = 250  # the policy alone after each burst (5 s)
    steer_noise: float = 0.2  # stationary std of the OU steering offset (× steer lock)
    accel_noise: float = 0.3  # stationary std of the OU pedal offset
    max_theta: float = 0.8  # rad: beyond it the car has spun
    min_speed: float = 10.0  # m/s after the transient: below it the car has stalled
    ou_rate: float = 0.1  # OU mean-reversion per step
    seed: int = 0
    offset: float = 0.0  # grid positions shifted by this share of the spacing (held-out runs)
    track: str = "g-track-1"
    kind: str = "ou"  # ou: noisy commands; offset: the policy on a shifted path (lane change)
    offset_max: float = 4.0  # m: |d*| drawn uniformly up to this
    offset_speed: tuple[float, float] = (0.5, 4.0)  # m/s: how fast d* moves, drawn uniformly


@dataclass
class Recording:
    """Every recorded step: path state, curvatures, next path state, run, phase."""

    state: np.ndarray  # (N, 5) d_e, θ_e, v_x, v_y, r
    curvature: np.ndarray  # (N, 3) at the start of the step
    next_state: np.ndarray  # (N, 5)
    run: np.ndarray  # (N,) int
    phase: np.ndarray  # (N,) POLICY / NOISE / TRANSIENT
    simulator_steps: int = 0
    left_track: list[int] = field(default_factory=list)  # runs that ended early (lost)
    fine_state: np.ndarray | None = None  # (N, 5) after the step's first 2 ms, NaN if unknown
    dt: float = DT  # the step next_state is taken after

    def select(self, keep: np.ndarray) -> Recording:
        return Recording(
            self.state[keep],
            self.curvature[keep],
            self.next_state[keep],
            self.run[keep],
            self.phase[keep],
            self.simulator_steps,
            list(self.left_track),
            None if self.fine_state is None else self.fine_state[keep],
            self.dt,
        )

    def fine(self) -> Recording:
        """The same steps with ``next_state`` the state after 2 ms (one physics step)."""
        if self.fine_state is None or not np.isfinite(self.fine_state).all():
            raise ValueError("this recording has no 2 ms successors: record it again")
        return replace(self, next_state=self.fine_state, dt=FINE_DT)

    @property
    def policy_steps(self) -> np.ndarray:
        """Rows that are transitions of the policy's closed loop (not the bursts)."""
        return self.phase != NOISE  # type: ignore[no-any-return]

    def transitions(self, source: str) -> TransitionSet:
        """The closed loop's transitions (the policy's steps) as a TransitionSet."""
        k = self.policy_steps
        return TransitionSet(
            system="torcs",
            source=source,
            states=list(PATH_STATES),
            dt=self.dt,
            state=self.state[k].tolist(),
            next_state=self.next_state[k].tolist(),
            episode=self.run[k].astype(int).tolist(),
            disturbances=list(CURVATURES),
            disturbance_values=self.curvature[k].tolist(),
        )

    def segments(self) -> list[np.ndarray]:
        """Row indices of each maximal stretch of policy steps that follows a burst."""
        out: list[np.ndarray] = []
        rows = np.arange(self.run.size)
        for r in np.unique(self.run):
            idx = rows[self.run == r]
            ph = self.phase[idx]
            start = None
            for j in range(idx.size):
                if ph[j] == POLICY and (j == 0 or ph[j - 1] == NOISE):
                    start = j
                if start is not None and (j + 1 == idx.size or ph[j + 1] != POLICY):
                    out.append(idx[start : j + 1])
                    start = None
        return out


def _ou(rng: np.random.Generator, z: np.ndarray, rate: float, std: np.ndarray) -> np.ndarray:
    """One step of z ← (1 − θ) z + σ √(2θ − θ²) ξ (stationary std σ)."""
    return (1.0 - rate) * z + std * np.sqrt(2.0 * rate - rate * rate) * rng.standard_normal(2)


def schedule(rng: np.random.Generator, cfg: PerturbConfig) -> np.ndarray:
    """The phase of each step of one run: transient, then bursts and recoveries."""
    ph = np.full(cfg.steps, POLICY, dtype=np.int8)
    ph[: cfg.transient] = TRANSIENT
    t = cfg.transient
    while t < cfg.steps:
        n = int(rng.integers(cfg.burst[0], cfg.burst[1] + 1))
        ph[t : t + n] = NOISE
        t += n + cfg.recover
    return ph


@dataclass
class _Offset:
    """The shifted path of one offset burst: ``d*`` moves from 0 at ``speed`` m/s towards
    ``target`` and stays there."""

    target: float
    speed: float

    def at(self, k: int) -> float:
        return float(np.sign(self.target)) * min(abs(self.target), self.speed * DT * (k + 1))


def _new_offset(rng: np.random.Generator, cfg: PerturbConfig) -> _Offset:
    target = float(rng.uniform(-cfg.offset_max, cfg.offset_max))
    return _Offset(target, float(rng.uniform(*cfg.offset_speed)))


def _lost(x: np.ndarray, cfg: PerturbConfig, t: int, moving: bool) -> bool:
    """Off the track, out of the race, spun, or stalled: below ``min_speed`` after the
    transient, or once the car had reached it (a car that spins in its start from rest)."""
    off = abs(x[S["d_e"]]) > x[S["width"]] / 2 or bool(int(x[S["car_state"]]) & P.CAR_STATE_OUT)
    spun = abs(x[S["theta_e"]]) > cfg.max_theta
    slow = x[S["v_x"]] < cfg.min_speed
    return off or spun or (slow and (moving or t >= cfg.transient))


def record_perturbed(
    policy: MlpPolicy,
    cfg: PerturbConfig,
    *,
    timeouts: Timeouts | None = None,
    say: Callable[[str], None] = print,
) -> Recording:
    """Drive ``cfg.starts`` runs from grid positions with bursts; record every step."""
    actor = policy_actor(policy)
    rng = np.random.default_rng(cfg.seed)
    std = np.array([cfg.steer_noise, cfg.accel_noise])
    cols: dict[str, list[np.ndarray | int]] = {k: [] for k in ("x", "w", "y", "y1", "run", "phase")}
    left: list[int] = []
    steps = 0
    with Session(Race(track=cfg.track), timeouts=timeouts) as probe:
        length = float(probe.state[S["track_length"]])
    starts = grid_starts(length, cfg.starts)
    spacing = (length - 10.0) / cfg.starts
    for e, start in enumerate(starts):
        ph = schedule(rng, cfg)
        z = np.zeros(2)
        where = float(round(start + cfg.offset * spacing, 1))
        with Session(Race(track=cfg.track, distance_to_start=where), timeouts=timeouts) as s:
            x = s.state
            shift: _Offset | None = None
            k = 0
            moving = False  # v_x has reached min_speed
            for t in range(cfg.steps):
                if ph[t] == NOISE and cfg.kind == "offset":
                    if shift is None:
                        shift, k = _new_offset(rng, cfg), 0
                    seen = x.copy()
                    seen[S["d_e"]] -= shift.at(k)
                    k += 1
                    a = np.asarray(actor(seen), dtype=np.float64)
                else:
                    shift = None
                    a = np.asarray(actor(x), dtype=np.float64)
                if ph[t] == NOISE and cfg.kind == "ou":
                    z = _ou(rng, z, cfg.ou_rate, std)
                    a = np.clip(a + z, -1.0, 1.0)
                else:
                    z = np.zeros(2)
                y = s.step(*commands(a))
                steps += 1
                lost = _lost(y, cfg, t, moving)
                moving = moving or y[S["v_x"]] >= cfg.min_speed
                cols["x"].append(x[PATH_INDEX].copy())
                cols["w"].append(np.array([x[S[c]] for c in CURVATURES]))
                cols["y"].append(y[PATH_INDEX].copy())
                cols["y1"].append(y[FINE_INDEX].copy())
                cols["run"].append(e)
                cols["phase"].append(int(ph[t]))
                x = y
                if lost:
                    left.append(e)
                    break
        say(f"run {e + 1}/{len(starts)} from {where:g} m: {steps} steps so far")
    return Recording(
        np.array(cols["x"]),
        np.array(cols["w"]),
        np.array(cols["y"]),
        np.array(cols["run"], dtype=np.int64),
        np.array(cols["phase"], dtype=np.int8),
        steps,
        left,
        np.array(cols["y1"]),
    )


def save(rec: Recording, path: str) -> None:
    np.savez_compressed(
        path,
        state=rec.state,
        curvature=rec.curvature,
        next_state=rec.next_state,
        run=rec.run,
        phase=rec.phase,
        simulator_steps=np.array(rec.simulator_steps),
        left_track=np.array(rec.left_track, dtype=np.int64),
        fine_state=np.full_like(rec.state, np.nan) if rec.fine_state is None else rec.fine_state,
        dt=np.array(rec.dt),
    )


def load(path: str) -> Recording:
    with np.load(path) as a:
        return Recording(
            a["state"],
            a["curvature"],
            a["next_state"],
            a["run"],
            a["phase"],
            int(a["simulator_steps"]),
            a["left_track"].tolist(),
            a.get("fine_state"),
            float(a["dt"]) if "dt" in a else DT,
        )
