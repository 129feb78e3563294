"""Linear MPC baseline: the instance's model linearised about the reference, one cvxpy
problem built once with DPP parameters and re-solved at every control step.

Reference: on the path at the target speed (``d_e = θ_e = 0``, speed ``v*``, every other
state 0), zero controls, κ = 0. The continuous Jacobians ``A = ∂f/∂x``, ``B = ∂f/∂u``,
``E = ∂f/∂κ`` there (central differences of the model's own equations) are discretised by zero-
order hold over ``Δt_mpc`` (``exp`` of the augmented matrix), so with ``z = x − x_ref``::

    z_{k+1} = A_d z_k + B_d u_k + E_d κ

The steady state of an arc, ``(z_ss κ, u_ss κ)``, solves ``A z_ss + B u_ss + E = 0`` with
``d_e`` and the speed on the reference (the other states free: heading and slip settle to
the arc's; the kinematic model gives δ = L κ, θ_e = 0). The problem, over a horizon N, in the
deviations ``e = z − z_ss κ``, ``w = u − u_ss κ`` (so that every parameter enters affinely
and the problem is DPP)::

    min  Σ_{k<N} e_kᵀ Q e_k + w_kᵀ R w_k + e_Nᵀ P e_N
    s.t. e_0 = z(x) − z_ss κ,  e_{k+1} = A_d e_k + B_d w_k,  u_low ≤ w_k + u_ss κ ≤ u_high

with P the discrete algebraic Riccati solution of (A_d, B_d, Q, R) (so without active bounds
and with κ = 0 the first input is the LQR law ``−K z``). Parameters: ``z_0`` and κ (the
current curvature; ``use_kappa = False`` passes 0 — the kinematic neural policy does not see
κ either). The first input ``w_0 + u_ss κ`` is applied (and clipped, as the environment does)
every env step.

Two backends solve that one QP. ``"cvxpy"`` is the problem above as written (the reference).
``"osqp"`` (the default) is the same QP condensed by hand and handed to OSQP once: with the
stacked deviations ``E = Φ e_0 + Γ W`` and ``Q̄ = blkdiag(Q, …, Q, P)``::

    min_W  ½ Wᵀ (2 (Γᵀ Q̄ Γ + R̄)) W + (2 Γᵀ Q̄ Φ e_0)ᵀ W   s.t.  u_low − u_ss κ ≤ W ≤ u_high − u_ss κ

so each step only updates the linear term and the bounds (``OSQP.update``; warm-started,
solution polished). When the unconstrained minimiser ``−H⁻¹ F e_0`` satisfies the bounds it is
the QP's exact solution (the problem is strictly convex) and OSQP is not called. cvxpy spends
2–5 ms per call mapping the parameters into its canonical form; the condensed solve takes
0.2–0.4 ms, which is what makes 1,000 MPC trajectories affordable. A test holds both backends
to an exact active-set solution of the same QP.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from abfcert.learn.instance import CONTROLS, Instance
from abfcert.systems.simulate import rhs

SOLVER = "OSQP"  # both backends; warm-started between steps
BACKENDS = ("osqp", "cvxpy")


@dataclass(frozen=True)
class MPCConfig:
    """Horizon N steps of ``dt`` seconds; ``q`` the state weights (in state order; missing
    trailing entries are 0), ``r`` the input weights ``(a, δ)``."""

    horizon: int = 20
    dt: float = 0.05
    q: tuple[float, ...] = (1.0, 1.0, 0.1, 0.0, 0.0)
    r: tuple[float, float] = (0.1, 1.0)
    use_kappa: bool = True
    eps: float = 1e-6  # OSQP's absolute and relative tolerances
    backend: str = "osqp"  # "osqp": the condensed QP; "cvxpy": the DPP problem as written


PARAMETER_NAMES = (
    "horizon",
    "dt",
    "q_1",
    "q_2",
    "q_3",
    "q_4",
    "q_5",
    "r_1",
    "r_2",
    "use_kappa",
    "eps",
)


def config_parameters(cfg: MPCConfig) -> dict[str, float]:
    """The configuration as the external controller block's numeric ``parameters`` (a
    candidate records them; :func:`config_from_parameters` rebuilds the same controller)."""
    q = [*cfg.q, *[0.0] * 5][:5]
    return {
        "horizon": float(cfg.horizon),
        "dt": cfg.dt,
        **{f"q_{i + 1}": float(v) for i, v in enumerate(q)},
        "r_1": cfg.r[0],
        "r_2": cfg.r[1],
        "use_kappa": 1.0 if cfg.use_kappa else 0.0,
        "eps": cfg.eps,
    }


def config_from_parameters(p: dict[str, float]) -> MPCConfig:
    missing = [k for k in PARAMETER_NAMES if k not in p]
    extra = sorted(set(p) - set(PARAMETER_NAMES))
    if missing or extra:
        raise ValueError(f"MPC parameters: missing {missing}, unknown {extra}")
    horizon = p["horizon"]
    if horizon != int(horizon) or not 1 <= horizon <= 200:
        raise ValueError(f"MPC horizon must be an integer in [1, 200], got {horizon:g}")
    if not (p["dt"] > 0 and p["eps"] > 0 and p["r_1"] > 0 and p["r_2"] > 0):
        raise ValueError("MPC dt, eps and the input weights r_1, r_2 must be > 0")
    if min(p[f"q_{i}"] for i in range(1, 6)) < 0 or p["use_kappa"] not in (0.0, 1.0):
        raise ValueError("MPC state weights must be ≥ 0 and use_kappa 0 or 1")
    return MPCConfig(
        horizon=int(horizon),
        dt=p["dt"],
        q=tuple(p[f"q_{i}"] for i in range(1, 6)),
        r=(p["r_1"], p["r_2"]),
        use_kappa=p["use_kappa"] == 1.0,
        eps=p["eps"],
    )


def mpc_block(instance: Instance, cfg: MPCConfig) -> dict[str, Any]:
    """The MPC as a candidate's external controller block: what it reads and its configuration
    (the checker evaluates nothing of it; a driver rebuilds it from these numbers)."""
    n = instance.n_states
    q = ", ".join(f"{v:g}" for v in cfg.q[:n])
    return {
        "kind": "external",
        "name": "mpc",
        "description": (
            f"linear MPC, the model ZOH-linearised at the reference (d_e = θ_e = 0, v = "
            f"{instance.target_speed:g} m/s), horizon {cfg.horizon} × {cfg.dt:g} s, Q = diag({q}), "
            f"R = diag({cfg.r[0]:g}, {cfg.r[1]:g}), Riccati terminal cost, actuator bounds as "
            f"constraints, {'reads κ' if cfg.use_kappa else 'κ = 0'}; the condensed QP solved by "
            f"OSQP (polished) at every control step (abfcert.learn.mpc)"
        ),
        "reads": [*instance.states, "kappa"] if cfg.use_kappa else list(instance.states),
        "controls": list(CONTROLS),
        "parameters": config_parameters(cfg),
    }


@dataclass(frozen=True)
class LinearModel:
    a: np.ndarray  # (n, n) discrete
    b: np.ndarray  # (n, m)
    e: np.ndarray  # (n,)
    z_ss: np.ndarray  # (n,) steady state deviation per unit κ
    u_ss: np.ndarray  # (m,) steady input per unit κ
    x_ref: np.ndarray  # (n,)


def linearise(instance: Instance, dt: float, h: float = 1e-6) -> LinearModel:
    """Central-difference Jacobians of f at the reference, discretised by zero-order hold."""
    f = rhs(instance.model())
    n, m = instance.n_states, 2
    x0, u0, w0 = instance.reference(), np.zeros(m), np.zeros(1)
    z = np.concatenate([x0, u0, w0])

    def col(i: int) -> np.ndarray:
        p, q = z.copy(), z.copy()
        p[i] += h
        q[i] -= h
        fp = f(p[None, :n], p[None, n : n + m], p[None, n + m :])[0]
        fq = f(q[None, :n], q[None, n : n + m], q[None, n + m :])[0]
        return (fp - fq) / (2 * h)  # type: ignore[no-any-return]

    jac = np.stack([col(i) for i in range(n + m + 1)], axis=1)  # (n, n + m + 1)
    aug = np.zeros((n + m + 1, n + m + 1))
    aug[:n] = jac * dt
    phi = scipy.linalg.expm(aug)
    a_d, b_d, e_d = phi[:n, :n], phi[:n, n : n + m], phi[:n, n + m]
    z_ss, u_ss = steady_state(instance, jac[:, :n], jac[:, n : n + m], jac[:, n + m])
    return LinearModel(a_d, b_d, e_d, z_ss, u_ss, x0)


def steady_state(
    instance: Instance, a: np.ndarray, b: np.ndarray, e: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(z_ss, u_ss)`` per unit κ with ``A z_ss + B u_ss + E = 0`` and ``z_ss = 0`` on d_e and
    the speed (the other states and both inputs free; least squares if not square)."""
    n = instance.n_states
    fixed = {instance.d_column, instance.speed_column}
    free = [i for i in range(n) if i not in fixed]
    mat = np.concatenate([a[:, free], b], axis=1)
    sol = np.linalg.lstsq(mat, -e, rcond=None)[0]
    z_ss = np.zeros(n)
    z_ss[free] = sol[: len(free)]
    return z_ss, sol[len(free) :]


def weights(instance: Instance, cfg: MPCConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q, R and the terminal P (discrete Riccati)."""
    q = np.zeros(instance.n_states)
    q[: min(len(cfg.q), q.size)] = cfg.q[: q.size]
    lin = linearise(instance, cfg.dt)
    qm, rm = np.diag(q), np.diag(cfg.r)
    p = scipy.linalg.solve_discrete_are(lin.a, lin.b, qm, rm)
    return qm, rm, p


def lqr_gain(instance: Instance, cfg: MPCConfig) -> np.ndarray:
    """``K = (R + BᵀPB)⁻¹ BᵀPA``: the unconstrained MPC's first input is ``−K z`` at κ = 0."""
    lin = linearise(instance, cfg.dt)
    _, rm, p = weights(instance, cfg)
    return np.linalg.solve(rm + lin.b.T @ p @ lin.b, lin.b.T @ p @ lin.a)  # type: ignore[no-any-return]


def condensed(
    lin: LinearModel, qm: np.ndarray, rm: np.ndarray, pm: np.ndarray, horizon: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(H, F)`` of the condensed QP: cost ``Wᵀ H W + 2 (F e_0)ᵀ W + const`` over the stacked
    inputs ``W = (w_0, …, w_{N−1})``, from ``E = Φ e_0 + Γ W`` and ``Q̄ = blkdiag(Q, …, Q, P)``:
    ``H = Γᵀ Q̄ Γ + R̄``, ``F = Γᵀ Q̄ Φ``."""
    n, m = lin.b.shape
    phi = np.zeros(((horizon + 1) * n, n))
    gam = np.zeros(((horizon + 1) * n, horizon * m))
    ak = np.eye(n)
    for k in range(horizon + 1):
        phi[k * n : (k + 1) * n] = ak
        ak = lin.a @ ak
    for k in range(1, horizon + 1):
        # e_k = A e_{k−1} + B w_{k−1}
        gam[k * n : (k + 1) * n] = lin.a @ gam[(k - 1) * n : k * n]
        gam[k * n : (k + 1) * n, (k - 1) * m : k * m] += lin.b
    qbar = scipy.linalg.block_diag(*([qm] * horizon + [pm]))
    rbar = scipy.linalg.block_diag(*([rm] * horizon))
    h = gam.T @ qbar @ gam + rbar
    return (h + h.T) / 2, gam.T @ qbar @ phi


@dataclass
class MPC:
    """The controller: ``policy(x, κ)`` solves one QP per row. ``solve_seconds`` collects the
    wall time of every solve (the solver call only; set-up excluded)."""

    instance: Instance
    cfg: MPCConfig = field(default_factory=MPCConfig)
    solve_seconds: list[float] = field(default_factory=list)
    failures: int = 0

    def __post_init__(self) -> None:
        if self.cfg.backend not in BACKENDS:
            raise ValueError(f"MPC backend {self.cfg.backend!r} (known: {', '.join(BACKENDS)})")
        self.lin = linearise(self.instance, self.cfg.dt)
        if self.cfg.backend == "cvxpy":
            self._build_cvxpy()
        else:
            self._build_osqp()

    def _build_osqp(self) -> None:
        import osqp
        import scipy.sparse as sp

        inst, cfg = self.instance, self.cfg
        qm, rm, pm = weights(inst, cfg)
        h, self._f = condensed(self.lin, qm, rm, pm, cfg.horizon)
        nw = h.shape[0]
        self._gain = np.linalg.solve(h, self._f)  # unconstrained minimiser W = −H⁻¹F e_0
        self._lo = np.tile(inst.action_low, cfg.horizon)
        self._hi = np.tile(inst.action_high, cfg.horizon)
        self._uss = np.tile(self.lin.u_ss, cfg.horizon)
        self._osqp = osqp.OSQP()
        self._osqp.setup(
            P=sp.csc_matrix(np.triu(2 * h)), q=np.zeros(nw), A=sp.identity(nw, format="csc"),
            l=self._lo.copy(), u=self._hi.copy(), eps_abs=cfg.eps, eps_rel=cfg.eps,
            polishing=True, warm_starting=True, verbose=False,
        )  # fmt: skip

    def _build_cvxpy(self) -> None:
        import cvxpy as cp

        inst, cfg = self.instance, self.cfg
        qm, rm, pm = weights(inst, cfg)
        n, m, big_n = inst.n_states, 2, cfg.horizon
        self._z0 = cp.Parameter(n, name="z0")
        self._kappa = cp.Parameter(name="kappa")
        e = cp.Variable((n, big_n + 1))
        w = cp.Variable((m, big_n))
        self._w = w
        lin = self.lin
        lo, hi = inst.action_low[:, None], inst.action_high[:, None]
        u_ss = lin.u_ss[:, None] @ cp.reshape(self._kappa, (1, 1), order="C")
        cons = [
            e[:, 0] == self._z0 - lin.z_ss * self._kappa,
            e[:, 1:] == lin.a @ e[:, :-1] + lin.b @ w,
            w + u_ss >= lo,
            w + u_ss <= hi,
        ]
        cost = cp.sum_squares(_root(qm) @ e[:, :-1]) + cp.sum_squares(_root(rm) @ w)
        cost += cp.quad_form(e[:, big_n], pm)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        assert self.problem.is_dcp(dpp=True)

    @property
    def name(self) -> str:
        return "mpc"

    def first_input(self, x: np.ndarray, kappa: float) -> np.ndarray:
        """Solve at one full state; the first input, clipped to the actuator box. A solve that
        fails (not optimal) falls back to the steady input and is counted."""
        k = float(kappa) if self.cfg.use_kappa else 0.0
        z0 = np.asarray(x, dtype=np.float64) - self.lin.x_ref
        w0 = self._solve_osqp(z0, k) if self.cfg.backend == "osqp" else self._solve_cvxpy(z0, k)
        if w0 is None:
            self.failures += 1
            w0 = np.zeros_like(self.lin.u_ss)
        u = w0 + self.lin.u_ss * k
        return np.clip(u, self.instance.action_low, self.instance.action_high)  # type: ignore[no-any-return]

    def _solve_osqp(self, z0: np.ndarray, kappa: float) -> np.ndarray | None:
        e0 = z0 - self.lin.z_ss * kappa
        shift = self._uss * kappa
        t0 = time.perf_counter()
        w = -(self._gain @ e0)
        if np.all(w >= self._lo - shift) and np.all(w <= self._hi - shift):
            # no bound active: the unconstrained minimiser is the QP's exact solution
            self.solve_seconds.append(time.perf_counter() - t0)
            return w[: self.lin.u_ss.size]
        self._osqp.update(q=2 * (self._f @ e0), l=self._lo - shift, u=self._hi - shift)
        with _c_stdout_silenced():
            res = self._osqp.solve(raise_error=False)
        self.solve_seconds.append(time.perf_counter() - t0)
        if res.info.status not in ("solved", "solved inaccurate") or res.x is None:
            return None
        return np.asarray(res.x[: self.lin.u_ss.size])

    def _solve_cvxpy(self, z0: np.ndarray, kappa: float) -> np.ndarray | None:
        self._z0.value = z0
        self._kappa.value = kappa
        t0 = time.perf_counter()
        self.problem.solve(
            solver=SOLVER, warm_start=True, eps_abs=self.cfg.eps, eps_rel=self.cfg.eps
        )
        self.solve_seconds.append(time.perf_counter() - t0)
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self._w.value is None:
            return None
        return np.asarray(self._w.value[:, 0])

    def __call__(self, x: np.ndarray, kappa: np.ndarray | None = None) -> np.ndarray:
        x = np.atleast_2d(x)
        k = np.zeros(x.shape[0]) if kappa is None else np.asarray(kappa, dtype=np.float64)
        k = np.broadcast_to(k.reshape(-1), (x.shape[0],))
        if x.shape[0] == 0:
            return np.empty((0, self.lin.u_ss.size))
        return np.stack([self.first_input(x[i], k[i]) for i in range(x.shape[0])])


@contextlib.contextmanager
def _c_stdout_silenced() -> Iterator[None]:
    """OSQP's C code prints "Polishing not needed …" to file descriptor 1 even with
    ``verbose=False`` (when the polish finds no active bound); it would land in the middle of
    ``abfcert drive``'s output. Only the solver call is silenced, at the descriptor level."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _root(m: np.ndarray) -> np.ndarray:
    """A symmetric square root of a positive semi-definite weight (``‖S x‖² = xᵀ M x``)."""
    vals, vecs = np.linalg.eigh(m)
    return (vecs * np.sqrt(np.maximum(vals, 0.0))) @ vecs.T  # type: ignore[no-any-return]
