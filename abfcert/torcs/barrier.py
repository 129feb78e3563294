"""The TORCS row: a barrier over (d_e, θ_e) for the SAC policy, from TORCS's transitions.

The barrier pipeline of :mod:`abfcert.learn.adversarial` with the simulator as its
:class:`~abfcert.learn.source.TransitionSource`:

* **recorded data** (:mod:`abfcert.torcs.perturbed`): runs from grid positions with bursts
  (lane changes by default: :data:`LANE_CHANGES`), then the policy; only the policy's own
  steps are transitions of the loop, over 2 ms (the state after the step's first physics
  step, ``RowConfig.fine``) or the 20 ms control period (:func:`at_step`);
* **safe states X_s**: those steps (the first ``transient_skip`` of each run, the start from
  rest, left out, the first ``safe_settle`` after each burst, and the last stretch of a run
  that lost the car: :func:`doomed_rows`), thinned to ``per_bin`` per cell of the 150 × 150
  grid, with the recorded successor of each; **unsafe** by kNN
  (:func:`abfcert.learn.knn.sample_unsafe`);
* **initial set**: the box of (d_e, θ_e) over the policy's own laps — the transient steps
  after ``transient_skip``, before the first burst — widened by ``initial_widen`` of its
  spread on each side (:func:`initial_box`);
* **counterexamples** relabelled safe get their full state by nearest-neighbour synthesis
  (:class:`abfcert.learn.synthesis.Synthesizer`) and, ``grid`` mode (the paper's: TORCS
  cannot be reset), the observed displacement of the nearest recorded transition
  ``o + (o′_nn − o_nn)``; ``state`` mode, TORCS placed at the synthesized state;
* **the sampled mode's queries** answered by :func:`abfcert.torcs.driver.answer_grid` over
  the recorded transitions (``grid``) or :func:`~abfcert.torcs.driver.answer_state`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from abfcert.learn.adversarial import BarrierConfig, _face_points, _unsafe_box_points
from abfcert.learn.barrier import TrainingSet
from abfcert.learn.instance import TORCS, BlackBoxInstance, Instance
from abfcert.learn.knn import sample_unsafe
from abfcert.learn.sampling import thin_uniform
from abfcert.learn.source import Box
from abfcert.learn.synthesis import Synthesizer
from abfcert.schema.transitions import QuerySet, TransitionSet
from abfcert.torcs.perturbed import NOISE, TRANSIENT, PerturbConfig, Recording

LANE_CHANGES = PerturbConfig(
    kind="offset", offset_max=2.0, offset_speed=(0.5, 3.0), burst=(100, 250)
)
"""The shipped row's runs: bursts of 2–5 s in which the policy follows a path shifted by up
to 2 m, moving at 0.5–3 m/s, then 5 s of the policy on the true path (issue 12's "steering
perturbations the robot can apply legally"). Noise bursts (:class:`PerturbConfig`'s
default) leave the yaw rate and slip of the noise behind them, and the policy's first steps
after one still move outward; after a lane change they are the policy's own."""
LANE_CHANGES_HELD_OUT = replace(LANE_CHANGES, starts=4, seed=1, offset=0.5)
"""Held-out runs: four grid positions half-way between the training ones, another seed."""


@dataclass(frozen=True)
class RowConfig:
    """The TORCS data: training and held-out recordings, and how they are used."""

    train: PerturbConfig = LANE_CHANGES
    holdout: PerturbConfig = LANE_CHANGES_HELD_OUT
    transient_skip: int = 250  # steps of each run's start from rest not used (5 s)
    initial_widen: float = 0.5
    per_bin: int = 40
    # how the sampled mode's queries are answered: grid (the paper's: the nearest recorded
    # transition), local (an affine fit of the nearest recorded ones), state (TORCS placed)
    mode: str = "grid"
    # how synthesized counterexamples get successors: grid (nearest recorded displacement)
    # or state (TORCS placed at the synthesized state)
    successor_mode: str = "grid"
    trajectories: int = 20
    # policy steps after each burst left out of the recorded states for the synthesis: their
    # hidden states are still the burst's, not what the policy produces at that observation
    settle: int = 100
    # policy steps after each burst before its states count as safe states (X_s, held out)
    safe_settle: int = 100
    # transitions over one physics step (2 ms, the state after the first of the period's ten)
    # instead of the 20 ms control period: the sampled mode's bloat L Δt shrinks tenfold
    fine: bool = True


def step_in_run(rec: Recording) -> np.ndarray:
    """The index of each recorded step within its run."""
    out = np.empty(rec.run.size, dtype=np.int64)
    for r in np.unique(rec.run):
        k = np.flatnonzero(rec.run == r)
        out[k] = np.arange(k.size)
    return out


def closed_loop_rows(rec: Recording, skip: int) -> np.ndarray:
    """Rows that are the policy's transitions, after the start from rest."""
    return (rec.phase != NOISE) & (step_in_run(rec) >= skip)  # type: ignore[no-any-return]


def steps_since_burst(rec: Recording) -> np.ndarray:
    """For each row, the policy steps since the last noisy one of its run (a large number
    when the run has had no burst yet)."""
    out = np.full(rec.run.size, np.iinfo(np.int64).max, dtype=np.int64)
    for r in np.unique(rec.run):
        k = np.flatnonzero(rec.run == r)
        j = np.arange(k.size)
        noisy = rec.phase[k] == NOISE
        last = np.maximum.accumulate(np.where(noisy, j, -1))
        seen = last >= 0
        out[k[seen]] = np.where(noisy[seen], 0, j[seen] - last[seen] - 1)
    return out


def synthesis_rows(rec: Recording, skip: int, settle: int) -> np.ndarray:
    """Rows whose full states feed the nearest-neighbour synthesis: the closed loop's,
    without the first ``settle`` policy steps after each burst."""
    keep = closed_loop_rows(rec, skip)
    return keep & (steps_since_burst(rec) >= settle) if settle > 0 else keep


def doomed_rows(rec: Recording) -> np.ndarray:
    """Rows of the last stretch of each run that ended early (lost control or off the track):
    the steps after its last noisy one. The policy drove them and lost the car, so they are
    true transitions (answers may use them) but not safe states."""
    out = np.zeros(rec.run.size, dtype=bool)
    for r in rec.left_track:
        k = np.flatnonzero(rec.run == r)
        noisy = np.flatnonzero(rec.phase[k] == NOISE)
        out[k[noisy[-1] + 1 :] if noisy.size else k] = True
    return out


def safe_rows(rec: Recording, skip: int, settle: int = 0) -> np.ndarray:
    """The policy's transitions after the start from rest that did not end in a loss, at
    least ``settle`` policy steps after a burst."""
    keep = closed_loop_rows(rec, skip) & ~doomed_rows(rec)
    return keep & (steps_since_burst(rec) >= settle) if settle > 0 else keep  # type: ignore[no-any-return]


def initial_box(
    rec: Recording, instance: Instance, skip: int, widen: float
) -> tuple[np.ndarray, np.ndarray]:
    """The box of the observed states of the policy's own laps (transient steps after the
    start from rest, before any burst, in runs that did not lose the car there), widened by
    ``widen`` of the spread on each side."""
    lap = (rec.phase == TRANSIENT) & (step_in_run(rec) >= skip) & ~doomed_rows(rec)
    if not lap.any():
        raise ValueError("no lap states after the start transient: record longer transients")
    obs = instance.observe(rec.state[lap])
    lo, hi = obs.min(axis=0), obs.max(axis=0)
    pad = widen * (hi - lo)
    return lo - pad, hi + pad


def with_initial(instance: BlackBoxInstance, lo: np.ndarray, hi: np.ndarray) -> BlackBoxInstance:
    """The instance with its initial box over the observed dimensions replaced."""
    ilo, ihi = list(instance.initial_lo), list(instance.initial_hi)
    for j, c in enumerate(instance.obs_columns):
        ilo[c], ihi[c] = float(lo[j]), float(hi[j])
    return replace(instance, initial_lo=tuple(ilo), initial_hi=tuple(ihi))


@dataclass
class TorcsSource:
    """Recorded TORCS data as the barrier pipeline's transition source."""

    instance: Instance
    rec: Recording
    holdout: Recording
    row: RowConfig
    policy_block: dict[str, Any]
    keep_transitions: Path | None = None
    track: str = "g-track-1"
    answered: list[TransitionSet] = field(default_factory=list)

    def __post_init__(self) -> None:
        if abs(self.instance.dt - self.rec.dt) > 1e-12:
            raise ValueError(
                f"the instance's step {self.instance.dt} s is not the recording's {self.rec.dt} s"
            )
        use = closed_loop_rows(self.rec, self.row.transient_skip)
        pool = synthesis_rows(self.rec, self.row.transient_skip, self.row.settle)
        self.x0 = self.rec.state[pool]
        self.x1 = self.rec.next_state[pool]
        self.w0 = self.rec.curvature[pool]
        self.synth = Synthesizer(self.instance, self.x0)
        self.recorded = TransitionSet(  # every closed-loop transition answers queries
            system="torcs",
            source=f"abfcert torcs barrier: TORCS {self.track}, perturbed grid runs, policy steps",
            states=list(self.instance.states),
            dt=self.instance.dt,
            state=self.rec.state[use].tolist(),
            next_state=self.rec.next_state[use].tolist(),
            disturbances=list(getattr(self.instance, "curvatures", ("kappa",))),
            disturbance_values=self.rec.curvature[use].tolist(),
        )

    @property
    def name(self) -> str:
        return {
            "grid": "TORCS, nearest recorded transitions",
            "local": "TORCS, local fits of the recorded transitions",
            "state": "TORCS placed at each query",
        }[self.row.mode]

    # ------------------------------------------------------------------ data
    def prepare(
        self, cfg: BarrierConfig, instance: Instance, rng: np.random.Generator
    ) -> tuple[TrainingSet, np.ndarray, dict[str, Any], np.ndarray]:
        keep = safe_rows(self.rec, self.row.transient_skip, self.row.safe_settle)
        both = np.hstack([self.rec.state[keep], self.rec.next_state[keep]])
        thin = thin_uniform(
            rng, both, instance.lo, instance.hi, instance.grid[0], self.row.per_bin,
            instance.obs_columns,
        )  # fmt: skip
        pick = thin[
            rng.choice(thin.shape[0], size=min(cfg.safe.n_safe, thin.shape[0]), replace=False)
        ]
        n = instance.n_states
        xs, xs_next = pick[:, :n], pick[:, n:]
        obs = instance.observe(xs)
        xu, knn_rounds = sample_unsafe(
            rng, obs, instance.lo, instance.hi, cfg.n_unsafe, m=cfg.knn_m, k=cfg.knn_k
        )
        cols = list(instance.obs_columns)
        init = rng.uniform(
            np.array(instance.initial_lo)[cols],
            np.array(instance.initial_hi)[cols],
            size=(cfg.anchors, len(cols)),
        )
        init_succ = self.successors(self.synth.full(init), None)
        ts = TrainingSet(
            np.concatenate([obs, init]),
            np.concatenate([instance.observe(xs_next)[:, None, :], init_succ]),
            np.concatenate(
                [
                    xu,
                    _face_points(rng, instance, cfg.anchors),
                    _unsafe_box_points(rng, instance, cfg.anchors),
                ]
            ),
            instance.dt,
        )
        holdout = self.holdout.state[
            safe_rows(self.holdout, self.row.transient_skip, self.row.safe_settle)
        ]
        stats = {
            "simulator_steps": self.rec.simulator_steps,
            "closed_loop_transitions": len(self.recorded.state),
            "synthesis_states": int(self.x0.shape[0]),
            "runs_lost": len(self.rec.left_track),
            "doomed_transitions": int(doomed_rows(self.rec).sum()),
            "thinned_pool": int(thin.shape[0]),
            "n_safe_recorded": int(xs.shape[0]),
            "n_unsafe_knn": int(xu.shape[0]),
            "knn_rounds": knn_rounds,
            "anchors_initial": cfg.anchors,
            "holdout_states": int(holdout.shape[0]),
        }
        return ts, holdout, stats, self.x0

    def successors(self, full: np.ndarray, over: Box | None) -> np.ndarray:
        """Observed successors (N, 1, d): the nearest recorded transition's displacement
        (grid mode) or TORCS placed at each state (state mode)."""
        inst = self.instance
        if full.shape[0] == 0:
            return np.empty((0, 1, len(inst.dims)))
        if self.row.successor_mode == "state":
            return self._placed_successors(full)
        idx = self.synth.nearest(inst.observe(full))
        move = inst.observe(self.x1[idx]) - inst.observe(self.x0[idx])
        return (inst.observe(full) + move)[:, None, :]  # type: ignore[no-any-return]

    def _placed_successors(self, full: np.ndarray) -> np.ndarray:
        from abfcert.torcs.driver import answer_state
        from abfcert.torcs.policy import from_json as policy_from_json

        inst = self.instance
        idx = self.synth.nearest(inst.observe(full))
        q = QuerySet(
            candidate_sha256="0" * 64,
            system="torcs",
            states=list(inst.states),
            disturbances=list(self.recorded.disturbances),
            dt=inst.dt,
            points=full.tolist(),
            disturbance_values=self.w0[idx].tolist(),
        )
        ts = answer_state(q, policy_from_json(self.policy_block), track=self.track, say=_quiet)
        out = self.successors_grid(full)
        got = np.array(ts.query, dtype=np.int64)
        if got.size:
            out[got, 0] = (
                inst.observe(np.array(ts.next_state))
                - inst.observe(np.array(ts.state))
                + inst.observe(full[got])
            )
        return out

    def successors_grid(self, full: np.ndarray) -> np.ndarray:
        inst = self.instance
        idx = self.synth.nearest(inst.observe(full))
        move = inst.observe(self.x1[idx]) - inst.observe(self.x0[idx])
        return (inst.observe(full) + move)[:, None, :]  # type: ignore[no-any-return]

    def trajectories(self) -> list[dict[str, Any]]:
        """Held-out recovery segments (policy after a burst), every 5th state."""
        out = []
        for seg in self.holdout.segments()[: self.row.trajectories]:
            pts = self.instance.observe(self.holdout.state[seg[::5]])
            out.append(
                {
                    "controller": "neural",
                    "dims": list(self.instance.dims),
                    "points": [[float(v) for v in p] for p in pts],
                }
            )
        return out

    # ------------------------------------------------------------------ queries
    def answer(self, candidate: bytes, queries: bytes) -> TransitionSet:
        from abfcert.torcs.driver import answer_grid, answer_local, answer_state
        from abfcert.torcs.policy import from_json as policy_from_json

        q = QuerySet.model_validate_json(queries)
        if self.row.mode == "state":
            ts = answer_state(q, policy_from_json(self.policy_block), track=self.track, say=_quiet)
        elif self.row.mode == "local":
            ts = answer_local(q, self.recorded)
        else:
            ts = answer_grid(q, self.recorded)
        self.answered.append(ts)
        return ts

    def final(self, candidate: bytes, workers: int) -> Any:
        from abfcert.learn.quickcheck import sampled_check

        return sampled_check(
            candidate, workers, answer=self.answer, keep_transitions=self.keep_transitions
        )


def _quiet(_: str) -> None:
    return None


def at_step(rec: Recording, row: RowConfig) -> Recording:
    """The recording with its successors over the row's step: 2 ms (``row.fine``) or 20 ms."""
    return rec.fine() if row.fine else rec


def torcs_instance(
    rec: Recording, row: RowConfig, base: BlackBoxInstance = TORCS
) -> BlackBoxInstance:
    """The TORCS instance with its initial box taken from the recorded laps and the
    recording's step (pass the recording through :func:`at_step` first)."""
    lo, hi = initial_box(rec, base, row.transient_skip, row.initial_widen)
    return replace(with_initial(base, lo, hi), dt=rec.dt)


@dataclass
class RowResult:
    run: Any  # abfcert.learn.adversarial.BarrierRun
    source: TorcsSource
    instance: BlackBoxInstance
    seconds: dict[str, float]


def run_row(
    policy_block: dict[str, Any],
    cfg: BarrierConfig,
    row: RowConfig,
    run_dir: Path,
    *,
    data: Path | None = None,
    keep_transitions: Path | None = None,
    base: BlackBoxInstance = TORCS,
    command: str = "",
    show_progress: bool = False,
    say: Any = print,
) -> RowResult:
    """Record (or load) the TORCS data, then the barrier pipeline with TORCS as its source."""
    import time

    from abfcert.learn.adversarial import run_barrier
    from abfcert.learn.runfolder import RunFolder
    from abfcert.torcs import perturbed
    from abfcert.torcs.policy import from_json as policy_from_json

    seconds: dict[str, float] = {}
    t = time.perf_counter()
    run = RunFolder(run_dir)
    train_path = data or run.path / "torcs-train.npz"
    hold_path = train_path.with_name(train_path.stem + "-holdout.npz")
    if train_path.exists() and hold_path.exists():
        rec, hold = perturbed.load(str(train_path)), perturbed.load(str(hold_path))
    else:
        pol = policy_from_json(policy_block)
        rec = perturbed.record_perturbed(pol, row.train, say=say)
        hold = perturbed.record_perturbed(pol, row.holdout, say=say)
        perturbed.save(rec, str(train_path))
        perturbed.save(hold, str(hold_path))
    seconds["record"] = round(time.perf_counter() - t, 2)
    rec, hold = at_step(rec, row), at_step(hold, row)
    step = dict(cfg.sampled_constants or ()).get("dt")
    if step is None or abs(float(step) - rec.dt) > 1e-12:
        raise ValueError(
            f"the sampled constants' dt {step} s is not the row's step {rec.dt} s: "
            "build the configuration with torcs_barrier(fine=row.fine)"
        )
    inst = torcs_instance(rec, row, base)
    src = TorcsSource(inst, rec, hold, row, policy_block, keep_transitions, track=row.train.track)
    t = time.perf_counter()
    res = run_barrier(
        cfg,
        policy_block,
        run,
        instance=inst,
        final_check=True,
        show_progress=show_progress,
        name=f"torcs-sac-barrier-{row.mode}",
        command=command,
        source=src,
    )
    seconds["barrier"] = round(time.perf_counter() - t, 2)
    return RowResult(res, src, inst, seconds)
