"""``abfcert evaluate``: closed-loop comparison of controllers on a candidate's instance (paper
Figs. 4 and 5a). Simulation, never proof.

* Initial states: ``N`` states drawn uniformly over the barrier's domain (observed dimensions)
  and the candidate's hidden-state box, kept when ``B ≥ 0`` and neither unsafe nor outside
  the full-state box (rejection sampling, seeded).
* Curvature: ``random`` (the env's piecewise-constant random tracks) or ``worst`` (a greedy
  adversary: at every step, of the two extreme curvatures the one whose successor has the
  smaller B; f is monotone in κ at fixed u, so an extreme is the step's worst).
* A trajectory *escapes* when a state it reaches has ``B < 0`` or lies outside the barrier's
  domain; it is *unsafe* when it reaches ``|d_e| ≥ 2.5``; rollouts stop there or outside the
  full-state box. Shares carry Wilson score 95 % intervals.
* Tracking: one run on a fixed path (straight, arcs at half and full curvature both ways)
  from a fixed offset; mean and max ``|d_e|``, ``|θ_e|``, ``|v − v*|``.
* Solve times: the wall time of each control call divided by its rows (per state).
* Drawing data in the file (bounded, for ``abfcert report --evaluation``):
  ``samples_per_mode`` trajectories of each curvature mode (the escaped ones first, up to
  half, then the first of the others) projected on the barrier's dimensions, each cut where
  its rollout ended and downsampled to at most :attr:`Limits.MAX_EVALUATION_POINTS` points;
  the tracking run downsampled to at most :attr:`Limits.MAX_TRACE_POINTS` points; the
  reference state (on the path, target speed).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from abfcert.errors import InputError
from abfcert.learn.instance import INSTANCES, KAPPA, Instance
from abfcert.learn.rollouts import Rollouts, rollout
from abfcert.learn.tracks import Tracks, random_tracks
from abfcert.schema.candidate import Candidate, MLPController
from abfcert.schema.common import Limits
from abfcert.schema.evaluation import (
    ControllerResult,
    Evaluation,
    EvaluationPath,
    Rate,
    SampleTrajectory,
    Scenario,
    SolveTimes,
    Tracking,
    TrackingTrace,
)
from abfcert.systems.simulate import rhs, rk4_step

CONTROLLERS = ("neural", "stanley", "stanley_noff", "mpc")
SCENARIOS = ("random", "worst")
Z95 = 1.959963984540054
Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]


def wilson(count: int, n: int, z: float = Z95) -> Rate:
    """The Wilson score interval ``(p̂ + z²/2n ± z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)``."""
    if n == 0:
        return Rate(count=0, n=0, share=0.0, ci_low=0.0, ci_high=1.0)
    p = count / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # at p̂ = 0 (or 1) the bound is exactly 0 (or 1): mid − half there is 0 up to rounding,
    # which would print as 2e-17 %
    lo = 0.0 if count == 0 else max(0.0, mid - half)
    hi = 1.0 if count == n else min(1.0, mid + half)
    return Rate(count=count, n=n, share=p, ci_low=lo, ci_high=hi)


def instance_of(c: Candidate) -> Instance:
    """The learner's instance for a candidate of a built-in model, with the candidate's own
    parameters, curvature interval and actuator bounds."""
    # one model may have several instances (the dynamic bicycle: over (d_e, θ_e) and over all
    # five states): the candidate's barrier dimensions pick one
    same = [i for i in INSTANCES.values() if i.model_name == c.system.model]
    base = next((i for i in same if list(i.dims) == list(c.domain.dims)), same[0] if same else None)
    if base is None or tuple(c.system.states) != base.states:
        raise InputError(
            f"evaluate simulates the built-in kinematic and dynamic bicycles; this candidate's "
            f"system is {c.system.model!r} with states {c.system.states}",
            field="system.model",
        )
    if [w.name for w in c.system.disturbances] != [KAPPA] or c.signals:
        raise InputError(
            "evaluate needs the curvature κ as the one disturbance and no extra signals",
            field="system.disturbances",
        )
    if list(c.domain.dims) != list(base.dims) or [u.name for u in c.system.controls] != [
        "a",
        "delta",
    ]:
        raise InputError(
            f"evaluate needs barrier dimensions {list(base.dims)} and controls [a, delta]",
            field="domain.dims",
        )
    k, (a, d) = c.system.disturbances[0], c.system.controls
    return replace(
        base,
        parameters=tuple(c.system.parameters.items()),
        kappa=(k.lo, k.hi),
        accel=(a.lo, a.hi),
        steer=(d.lo, d.hi),
    )


@dataclass
class Timed:
    """A policy that records the per-state wall time of every call; ``bar`` advances once a
    call (one env step of the whole batch)."""

    policy: Policy
    seconds: list[float] = field(default_factory=list)
    tick: Callable[[], None] | None = None

    def __call__(self, x: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        u = self.policy(x, kappa)
        self.seconds.append((time.perf_counter() - t0) / max(1, x.shape[0]))
        if self.tick is not None:
            self.tick()
        return u


def neural_policy(c: Candidate, instance: Instance) -> Policy:
    """The candidate's own controller: an MLP as the learner evaluates it (the checker's
    semantics), or an analytic law through the checker's compiled expressions; saturated."""
    if isinstance(c.controller, MLPController):
        from abfcert.learn.policy import controller

        return controller(c.controller.model_dump(), instance)
    from abfcert.check.problem import compile_candidate

    prob = compile_candidate(c)

    def law(x: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        var = np.column_stack([x, np.broadcast_to(np.asarray(kappa).reshape(-1), x.shape[:1])])
        return np.clip(prob.policy.points(var), prob.control_lo, prob.control_hi)

    return law


def baseline(name: str, c: Candidate, instance: Instance) -> tuple[Policy, str, Any]:
    """The policy, its description, and the object holding solver statistics (MPC)."""
    from abfcert.learn.stanley import Stanley, StanleyGains

    if name == "neural":
        return neural_policy(c, instance), f"the candidate's controller ({c.controller.kind})", None
    if name in ("stanley", "stanley_noff"):
        g = StanleyGains(feedforward=name == "stanley")
        law = Stanley(instance, g)
        ff = "with curvature feed-forward atan(Lκ)" if g.feedforward else "no feed-forward"
        return (
            law,
            f"Stanley front-axle law, k = {g.k}/s, k_soft = {g.k_soft} m/s, speed loop "
            f"k_v = {g.k_v}/s, {ff}; saturated",
            None,
        )
    if name == "mpc":
        from abfcert.learn.mpc import MPC, SOLVER

        m = MPC(instance)
        cfg = m.cfg
        return (
            m,
            f"linear MPC ({SOLVER} on the condensed QP; cvxpy DPP form as the reference), model ZOH-linearised at the reference, "
            f"horizon {cfg.horizon} × {cfg.dt} s, Q = diag{cfg.q[: instance.n_states]}, "
            f"R = diag{cfg.r}, Riccati terminal cost, reads κ: {cfg.use_kappa}; re-solved every "
            f"{instance.dt} s step; saturated",
            m,
        )
    raise InputError(
        f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})", field="--controllers"
    )


@dataclass(frozen=True)
class Setup:
    candidate: Candidate
    instance: Instance
    barrier: Callable[[np.ndarray], np.ndarray]  # B over rows of full states
    hidden_lo: np.ndarray
    hidden_hi: np.ndarray


def setup(c: Candidate) -> Setup:
    from abfcert.check.problem import compile_candidate

    inst = instance_of(c)
    prob = compile_candidate(c)
    cols = list(inst.obs_columns)

    def b(x: np.ndarray) -> np.ndarray:
        return prob.barrier.points(np.ascontiguousarray(x[:, cols]))

    if inst.hidden:
        assert c.hidden is not None
        order = [c.hidden.dims.index(h) for h in inst.hidden]
        h_lo, h_hi = np.array(c.hidden.lo)[order], np.array(c.hidden.hi)[order]
    else:
        h_lo = h_hi = np.zeros(0)
    return Setup(c, inst, b, h_lo, h_hi)


def initial_states(
    s: Setup, n: int, rng: np.random.Generator, *, within: str = "barrier"
) -> np.ndarray:
    """``n`` full states with ``B ≥ 0``, uniform over the barrier's domain (``within =
    "barrier"``) or over the candidate's initial boxes (``"initial"``) × the hidden-state box,
    by rejection."""
    inst = s.instance
    boxes = [(inst.lo, inst.hi)] if within == "barrier" else initial_boxes(s)
    got: list[np.ndarray] = []
    have = 0
    m = max(4 * n, 1024)
    for _ in range(200):
        x = np.zeros((m, inst.n_states))
        which = rng.integers(len(boxes), size=m)
        lo = np.stack([boxes[i][0] for i in which])
        hi = np.stack([boxes[i][1] for i in which])
        x[:, list(inst.obs_columns)] = lo + (hi - lo) * rng.random((m, len(inst.dims)))
        if inst.hidden:
            x[:, list(inst.hidden_columns)] = rng.uniform(
                s.hidden_lo, s.hidden_hi, (m, len(inst.hidden))
            )
        ok = (s.barrier(x) >= 0) & inst.in_domain(x) & ~inst.unsafe(x)
        got.append(x[ok])
        have += int(ok.sum())
        if have >= n:
            return np.concatenate(got)[:n]
    raise InputError(
        f"found only {have} states with B ≥ 0 in {200 * m:,} draws; is the barrier's safe "
        "set (inside the chosen region) empty?",
        field="barrier",
    )


def initial_boxes(s: Setup) -> list[tuple[np.ndarray, np.ndarray]]:
    """The candidate's initial boxes over the barrier's dimensions (unlisted ones: the
    domain's extent)."""
    inst, out = s.instance, []
    for box in s.candidate.initial:
        lo, hi = inst.lo.copy(), inst.hi.copy()
        for d, a, b in zip(box.dims, box.lo, box.hi, strict=True):
            i = inst.dims.index(d)
            lo[i], hi[i] = a, b
        out.append((lo, hi))
    return out


class Adversary:
    """The greedy adversary: per row, the extreme κ whose one-step successor has the smaller B.
    The controls it computed for the chosen κ are returned when the rollout then asks the
    policy at the same states (no second solve)."""

    def __init__(self, s: Setup, policy: Policy) -> None:
        self.s, self.policy = s, policy
        self.f = rhs(s.instance.model())
        self.ends = np.array(s.instance.kappa)
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def kappa(self, x: np.ndarray, t: int) -> np.ndarray:
        inst = self.s.instance
        us, bs = [], []
        for k in self.ends:
            kk = np.full((x.shape[0], 1), k)
            u = self.policy(x, kk)
            us.append(u)
            bs.append(self.s.barrier(rk4_step(self.f, x, u, kk, inst.dt)))
        pick = np.argmin(np.stack(bs, axis=1), axis=1)
        k = self.ends[pick]
        self._cache = (x.copy(), k, np.where(pick[:, None] == 0, us[0], us[1]))
        return k  # type: ignore[no-any-return]

    def controls(self, x: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        c = self._cache
        if c is not None and np.array_equal(c[0], x) and np.array_equal(c[1], kappa.reshape(-1)):
            return c[2]
        return self.policy(x, kappa)


def outcome(s: Setup, r: Rollouts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per trajectory: escaped {B ≥ 0} (or the barrier's domain), unsafe, left the box."""
    inst = s.instance
    steps, n = r.alive.shape
    reached = r.alive.copy()
    reached[1:] |= r.alive[:-1]  # the state that ended a rollout was reached too
    flat = r.states.reshape(-1, inst.n_states)
    b = s.barrier(flat).reshape(steps, n)
    obs = inst.observe(flat)
    outside = ~np.all((obs >= inst.lo) & (obs <= inst.hi), axis=1).reshape(steps, n)
    escaped = np.any(reached & ((b < 0) | outside), axis=0)
    final = r.states[-1]
    unsafe = inst.unsafe(final) & r.failed
    left = r.failed & ~unsafe
    return escaped, unsafe, left


def evaluation_path(inst: Instance) -> tuple[Tracks, np.ndarray]:
    """The fixed path and initial state of the tracking run."""
    k_lo, k_hi = inst.kappa
    breaks = np.array([[60.0, 160.0, 260.0, 320.0, 420.0, 520.0]])
    kappa = np.array([[0.0, 0.5 * k_hi, k_hi, 0.0, 0.5 * k_lo, k_lo]])
    x0 = np.zeros(inst.n_states)
    x0[0] = 0.5
    x0[inst.speed_column] = inst.target_speed + 1.0
    return Tracks(breaks, kappa), x0


def path_steps(inst: Instance, path: Tracks) -> int:
    """Steps to drive the whole path once at the target speed (plus 10 %)."""
    return math.ceil(1.1 * float(path.breaks[0, -1]) / inst.target_speed / inst.dt)


def tracking(inst: Instance, r: Rollouts) -> Tracking:
    run = r.alive[:, 0]
    x = r.states[run, 0]
    d, th = np.abs(x[:, 0]), np.abs(x[:, 1])
    dv = np.abs(x[:, inst.speed_column] - inst.target_speed)
    return Tracking(
        mean_abs_d_e=float(d.mean()),
        max_abs_d_e=float(d.max()),
        mean_abs_theta_e=float(th.mean()),
        max_abs_theta_e=float(th.max()),
        mean_abs_dv=float(dv.mean()),
        max_abs_dv=float(dv.max()),
        failed=bool(r.failed[0]),
    )


def thinned(n: int, limit: int) -> np.ndarray:
    """At most ``limit`` indices of ``range(n)``, evenly spaced, always the first and last."""
    if n <= limit:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, limit)).astype(int))


def samples(
    inst: Instance, r: Rollouts, escaped: np.ndarray, mode: str, k: int
) -> list[SampleTrajectory]:
    """``k`` trajectories over the barrier's dims, cut where each rollout ended (the ending
    state kept) and downsampled (see the module doc): the escaped ones first, up to half of
    ``k`` (the figure should show what the escape bars count), then the first of the others."""
    n = r.states.shape[1]
    esc = np.flatnonzero(escaped[:n])[: k // 2]
    rest = np.setdiff1d(np.arange(n), esc)[: k - esc.size]
    out = []
    for j in np.sort(np.concatenate([esc, rest])).tolist():
        last = min(int(r.alive[:, j].sum()), r.states.shape[0] - 1)
        seg = inst.observe(r.states[: last + 1, j])
        idx = thinned(seg.shape[0], Limits.MAX_EVALUATION_POINTS)
        out.append(
            SampleTrajectory(
                kappa=mode,
                points=seg[idx].tolist(),
                escaped=bool(escaped[j]),
                steps=last,
            )
        )
    return out


def trace(inst: Instance, r: Rollouts) -> TrackingTrace:
    """The tracking run (row 0) up to where it ended, downsampled."""
    last = min(int(r.alive[:, 0].sum()), r.states.shape[0] - 1)
    x = r.states[: last + 1, 0]
    idx = thinned(x.shape[0], Limits.MAX_TRACE_POINTS)
    x = x[idx]
    return TrackingTrace(
        t=(idx * inst.dt).tolist(),
        d_e=x[:, inst.d_column].tolist(),
        theta_e=x[:, inst.states.index("theta_e")].tolist(),
        dv=(x[:, inst.speed_column] - inst.target_speed).tolist(),
    )


def times(seconds: list[float], failures: int) -> SolveTimes:
    a = np.array(seconds) if seconds else np.zeros(1)
    return SolveTimes(
        calls=len(seconds),
        median=float(np.median(a)),
        p95=float(np.quantile(a, 0.95)),
        max=float(a.max()),
        failures=failures,
    )


@dataclass
class Run:
    """What the figures need beyond the JSON: a few trajectories and the tracking run."""

    trajectories: dict[str, np.ndarray] = field(default_factory=dict)  # (T+1, k, n), worst κ
    alive: dict[str, np.ndarray] = field(default_factory=dict)
    tracks: dict[str, np.ndarray] = field(default_factory=dict)  # (T+1, n)
    setup: Setup | None = None


def evaluate(
    c: Candidate,
    data: bytes,
    controllers: list[str],
    *,
    n: int = 1000,
    seconds: float = 3.0,
    seed: int = 0,
    track_seconds: float | None = None,
    within: str = "barrier",
    show: bool = True,
    keep: int = 20,
    samples_per_mode: int = Limits.MAX_EVALUATION_SAMPLES // len(SCENARIOS),
) -> tuple[Evaluation, Run]:
    """Every controller under both curvature modes from the same initial states."""
    from abfcert.learn.policy import versions
    from abfcert.learn.progress import bar

    t_start = time.monotonic()
    s = setup(c)
    inst = s.instance
    steps = max(1, round(seconds / inst.dt))
    rng = np.random.default_rng(seed)
    x0 = initial_states(s, n, rng, within=within)
    track_seed = int(rng.integers(2**31))
    path, px0 = evaluation_path(inst)
    results, run = [], Run(setup=s)
    for name in controllers:
        policy, desc, solver = baseline(name, c, inst)
        timed = Timed(policy)
        scen, drawn = [], []
        for mode in SCENARIOS:
            calls = steps if mode == "random" else 2 * steps  # the adversary tries both ends
            with bar(f"{name}, {mode} κ", calls, enabled=show) as b:
                timed.tick = b.advance
                if mode == "random":
                    tr = random_tracks(np.random.default_rng(track_seed), n, inst.kappa)
                    r = rollout(inst, timed, x0, steps, tracks=tr)
                else:
                    adv = Adversary(s, timed)
                    r = rollout(inst, adv.controls, x0, steps, kappa=adv.kappa)
            esc, uns, left = outcome(s, r)
            scen.append(
                Scenario(
                    kappa=mode,
                    escaped=wilson(int(esc.sum()), n),
                    unsafe=wilson(int(uns.sum()), n),
                    left_domain=wilson(int(left.sum()), n),
                )
            )
            drawn += samples(inst, r, esc, mode, samples_per_mode)
            if mode == "worst":
                run.trajectories[name] = r.states[:, :keep]
                run.alive[name] = r.alive[:, :keep]
        timed.tick = None
        t_steps = (
            path_steps(inst, path) if track_seconds is None else round(track_seconds / inst.dt)
        )
        tr_run = rollout(inst, timed, px0[None, :], max(1, t_steps), tracks=path)
        run.tracks[name] = tr_run.states[:, 0]
        fails = solver.failures if solver is not None else 0
        results.append(
            ControllerResult(
                name=name,
                description=desc,
                scenarios=scen,
                tracking=tracking(inst, tr_run),
                solve_times=times(timed.seconds, fails),
                samples=drawn,
                trace=trace(inst, tr_run),
            )
        )
    ev = Evaluation(
        candidate_name=c.name,
        candidate_sha256=hashlib.sha256(data).hexdigest(),
        system=inst.name,
        states=list(inst.states),
        barrier_dims=list(inst.dims),
        n_trajectories=n,
        seconds=steps * inst.dt,
        dt=inst.dt,
        seed=seed,
        initial_states=(
            "uniform over the barrier's domain"
            if within == "barrier"
            else "uniform over the candidate's initial boxes"
        )
        + " × the hidden-state box, kept where B ≥ 0, not unsafe and inside the full-state box",
        path=EvaluationPath(
            breaks=path.breaks[0].tolist(), kappa=path.kappa[0].tolist(), x0=px0.tolist()
        ),
        controllers=results,
        wall_seconds=round(time.monotonic() - t_start, 3),
        versions=versions(),
        reference=inst.reference().tolist(),
    )
    return ev, run
