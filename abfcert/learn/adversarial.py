"""Stages 2–5: data, barrier training and the adversarial loop against the checker.

Round 0 trains the barrier from scratch on ``X_s`` (rollouts) and ``X_u`` (kNN); every round
then exports the candidate, runs the quick check (the checker's interval algorithm on the cells
near B = 0, no refinement; or, the paper's loop, its sampled mode answered by the equations
driver), takes the uncertified cells' centres as counterexamples, relabels them by kNN
majority, adds them (safe ones with their transitions) and retrains from the current weights.
The loop stops when the number of uncertified cells has not decreased for ``patience`` rounds
(or after ``max_rounds``); the round with the smallest per-class ε (plus the share of sign
failures) is kept and gets one full check (refinement, witness search) at the end.

Partial observation (a barrier over some of the states, paper §IV-c): the data are
observations; rollouts record full states; every safe observation that no rollout visited
(counterexamples, relabelled safe) gets a full state by nearest-neighbour synthesis
(:mod:`abfcert.learn.synthesis`) before its transitions are simulated; and each round's
candidate declares the hidden box H chosen from the recorded states near its {B = 0}
(:mod:`abfcert.learn.hiddenbox`). With ``lie_over_hidden`` the transitions of every safe
observation are taken from each vertex of a fixed box H instead of the synthesized hidden
state, so the finite-difference Lie term is trained against the worst case over H (what the
interval mode proves) rather than the paper's nearest neighbour.

Two levers for the sampled estimate under partial observation, beyond the paper: the recorded
states for the synthesis may leave out the first ``synthesis_skip`` steps of each rollout
(their hidden states are the box's draws, which the closed loop has not yet made consistent
with the observation: a car at a large heading error with r ≈ 0 has not begun to turn back);
and with ``lie_band`` the Lie term is charged on observations spread over the whole domain,
wherever they lie near the current {B = 0} and whatever their label (``barrier.py``), at the
hidden states the sampled mode will synthesize there, so that the zero level is shaped to the
synthesized flow rather than only to the safe data.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from abfcert.errors import InputError
from abfcert.learn import candidate as cbuild
from abfcert.learn.barrier import (
    ANCHOR_KEYS,
    AnchorLoss,
    BandLoss,
    LossWeights,
    TrainingSet,
    make_net,
    train,
)
from abfcert.learn.export import barrier_block
from abfcert.learn.hiddenbox import HiddenBoxConfig, choose_box, outside
from abfcert.learn.instance import KINEMATIC, Instance
from abfcert.learn.knn import relabel, sample_unsafe
from abfcert.learn.policy import SPEED_CAP_SHARE, controller, speed_cap_signs, versions
from abfcert.learn.progress import bar, say
from abfcert.learn.quickcheck import QuickChecker
from abfcert.learn.rollouts import Policy
from abfcert.learn.runfolder import RunFolder
from abfcert.learn.sampling import SafeConfig, holdout_states, safe_states, successors
from abfcert.learn.sidecheck import side_witnesses, worst_points
from abfcert.learn.source import TransitionSource
from abfcert.learn.synthesis import Synthesizer


@dataclass(frozen=True)
class BarrierConfig:
    seed: int = 0
    safe: SafeConfig = field(default_factory=SafeConfig)
    n_unsafe: int = 10_000
    knn_k: int = 10
    knn_m: int = 4000
    anchors: int = 2000
    weights: LossWeights = field(default_factory=LossWeights)
    hidden: int = 256
    first_steps: int = 2000
    round_steps: int = 300
    lr: float = 3e-3
    round_lr: float = 1e-3
    batch: int = 2048
    max_rounds: int = 50
    patience: int = 5
    max_counterexamples: int = 2000
    workers: int = 2
    final_depth: int = 2
    speed_check: bool = True
    # partial observation (ignored when the barrier reads every state)
    loop_check: str = "interval"  # the quick check of the rounds: interval or sampled
    hidden_box: HiddenBoxConfig = field(default_factory=HiddenBoxConfig)
    # the sampled mode's constants (name, value): a float, or one per barrier dimension
    sampled_constants: tuple[tuple[str, float | tuple[float, ...]], ...] = ()
    lie_over_hidden: tuple[tuple[float, ...], tuple[float, ...]] | None = None  # a fixed H
    full_states_limit: int = 20_000
    lie_on_counterexamples: bool = False  # the Lie term on every counterexample (barrier.py)
    # the Lie term near {B = 0} (barrier.py): this many observations drawn uniformly over the
    # domain with synthesized hidden states, charged where |B| < lie_band_width
    lie_band: int = 0
    lie_band_width: float = 0.1
    lie_band_weight: float = 1.0
    lie_band_margin: float = 0.5
    # more recorded full states for the synthesis (not safe states): non-failing rollouts
    # from this box, every ``safe.stride`` steps, thinned to ``synthesis_per_bin`` per bin
    synthesis_rollouts: int = 0
    synthesis_init: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    synthesis_per_bin: int = 2
    synthesis_skip: int = 0  # steps left out at the start of each (their hidden states unsettled)
    trajectories: int = 0  # closed-loop rollouts from the initial set recorded in the candidate
    # the loop as deployed: every check of the rounds (and the final one) certifies it
    hold_dt: float | None = None  # the control held over each period (sample-and-hold)
    precision: str | None = None  # the controller network's arithmetic ("float32" for torch)
    # in 4-D and up no boundary cell certifies unrefined: the rounds also refine this many of
    # the uncertified cells (cyclic split, ``refine_leaves`` leaves each) and learn from those
    refine_sample: int = 0
    refine_leaves: int = 512
    # the side conditions' counterexamples: the prescribed-sign cells where float B is most
    # wrong, this many, worst first (quickcheck.QuickChecker.sign_failures); 0: a random pick
    worst_signs: int = 0
    # safe anchors on the initial box's surface (its faces of every dimension and its 2^d
    # vertices), where B ≥ 0 is hardest to hold and uniform anchors in 5-D almost never fall
    initial_surface: int = 0
    # safe-state rollouts started there too (the vertices and this many surface points): the
    # closed loop from the box's corners sweeps tubes that uniform starts almost never enter,
    # and {B ≥ 0} must hold along them for the initial box to lie inside it
    initial_surface_rollouts: int = 0
    # the initial states' own term (barrier.py): the initial anchors (uniform and surface)
    # charged w_i φ(m_i − B) on a batch of their own, so that the rounds cannot trade them away
    initial_weight: float = 0.0
    initial_margin: float = 0.2
    # and each round, this many fresh points of the initial box's surface (and its vertices)
    # in float: those with B < m_i join the initial states, worst first; the points with B < 0
    # count first in the choice of the round (the check would prove such a failure)
    initial_probe: int = 0
    # the same for the unsafe boxes (B ≤ −m_o): their anchors get a term of their own, and
    # each round's probe (uniform in the boxes, half of it on their inner faces |d_e| = d_u)
    # adds the points with B > −m_o; those with B ≥ 0 rank the round with the initial ones
    unsafe_weight: float = 0.0
    unsafe_margin: float = 0.2
    unsafe_probe: int = 0
    # and for the domain's faces (the enclosure rule B < 0 on ∂D): the face anchors' term and
    # a probe of uniform points on ∂D; held in on the initial box and off the unsafe boxes, the
    # rounds otherwise trade a few cells of ∂D away (measured: 36 proven enclosure failures)
    face_weight: float = 0.0
    face_margin: float = 0.2
    face_probe: int = 0
    # and each round, the check's own proof of enclosure and separation (sidecheck.py): the
    # cells it leaves unproved are searched in float (this many uniform points each, the
    # worst few climbing) and their worst points join the face, unsafe-box and initial
    # anchors; its unproved cells, which reject a candidate, count first in the round's choice
    side_check: int = 0
    # the Lie term robust to the controls' bound (ρ, a share of each control's half-range):
    # every state also gets successors under the policy's action moved by ±ρ·half-range in
    # each control (the 2^m corners, saturated to U). The check bounds the controls over a
    # leaf with a relaxation gap, and L_f B must stay positive across it for a leaf to certify
    control_margin: float = 0.0

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        if not self.partial_fields_used():  # the kinematic row's records stay as they were
            for k in _PARTIAL_FIELDS:
                d.pop(k)
        if all(getattr(self, k) is None for k in _DEPLOYED_FIELDS):  # likewise every row's
            for k in _DEPLOYED_FIELDS:
                d.pop(k)
        if self.refine_sample == 0:
            for k in ("refine_sample", "refine_leaves"):
                d.pop(k)
        for k in (
            "worst_signs",
            "initial_surface",
            "initial_surface_rollouts",
            "initial_probe",
            "unsafe_probe",
            "face_probe",
            "side_check",
            "control_margin",
        ):  # every earlier record stays as it was
            if getattr(self, k) == 0:
                d.pop(k)
        for side in ("initial", "unsafe", "face"):
            if getattr(self, f"{side}_weight") == 0:
                for k in (f"{side}_weight", f"{side}_margin"):
                    d.pop(k)
        return d

    def partial_fields_used(self) -> bool:
        return any(getattr(self, k) != getattr(_DEFAULT, k) for k in _PARTIAL_FIELDS)

    @staticmethod
    def from_json(d: dict[str, Any]) -> BarrierConfig:
        d = dict(d)
        safe = SafeConfig(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("safe").items()}
        )
        w = LossWeights(**d.pop("weights"))
        if "hidden_box" in d:
            d["hidden_box"] = HiddenBoxConfig(**d["hidden_box"])
        if "sampled_constants" in d:
            d["sampled_constants"] = tuple(
                (k, tuple(v) if isinstance(v, list) else v) for k, v in d["sampled_constants"]
            )
        for key in ("lie_over_hidden", "synthesis_init"):
            if d.get(key) is not None:
                d[key] = tuple(tuple(v) for v in d[key])
        return BarrierConfig(safe=safe, weights=w, **d)


_PARTIAL_FIELDS = (
    "loop_check",
    "hidden_box",
    "sampled_constants",
    "lie_over_hidden",
    "full_states_limit",
    "lie_on_counterexamples",
    "lie_band",
    "lie_band_width",
    "lie_band_weight",
    "lie_band_margin",
    "synthesis_rollouts",
    "synthesis_init",
    "synthesis_per_bin",
    "synthesis_skip",
    "trajectories",
)
_DEPLOYED_FIELDS = ("hold_dt", "precision")
_DEFAULT = BarrierConfig()


def _face_points(rng: np.random.Generator, instance: Instance, n: int) -> np.ndarray:
    """Uniform points on the faces of the domain (B < 0 there is the enclosure rule)."""
    d = instance.lo.size
    x = rng.uniform(instance.lo, instance.hi, size=(n, d))
    axis = rng.integers(0, d, size=n)
    side = rng.integers(0, 2, size=n)
    x[np.arange(n), axis] = np.where(side == 1, instance.hi[axis], instance.lo[axis])
    return x


def initial_surface_points(
    instance: Instance, n: int, seed: int, stream: int = 0x1B5
) -> np.ndarray:
    """The 2^d vertices of the initial box, then ``n`` points on its surface: uniform in the
    box, each coordinate moved to one of its ends with probability ½ (at least one is), so
    every face dimension is drawn. Their own generator (``stream`` tells the anchors' from the
    rollout starts'): the other data stay as without them."""
    lo, hi = np.array(instance.initial_lo), np.array(instance.initial_hi)
    d = lo.size
    vertices = hidden_vertices((instance.initial_lo, instance.initial_hi))
    rng = np.random.default_rng((seed, stream))
    x = rng.uniform(lo, hi, size=(n, d))
    snap = rng.random((n, d)) < 0.5
    snap[np.arange(n), rng.integers(0, d, size=n)] = True
    end = np.where(rng.random((n, d)) < 0.5, hi, lo)
    return np.concatenate([vertices, np.where(snap, end, x)])


def _unsafe_box_points(rng: np.random.Generator, instance: Instance, n: int) -> np.ndarray:
    """Uniform points in the two unsafe boxes |d_e| ≥ 2.5 (B < 0 there is separation)."""
    x = rng.uniform(instance.lo, instance.hi, size=(n, instance.lo.size))
    j = instance.dims.index("d_e")
    x[:, j] = rng.uniform(instance.unsafe_d, instance.hi[j], size=n) * rng.choice(
        [-1.0, 1.0], size=n
    )
    return x


def sign_boxes(
    instance: Instance,
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[tuple[np.ndarray, np.ndarray]]]:
    """The unsafe and initial boxes as full (lo, hi) vectors over the domain."""
    lo, hi = instance.lo, instance.hi
    j = instance.dims.index("d_e")
    right_lo, left_hi = lo.copy(), hi.copy()
    right_lo[j], left_hi[j] = instance.unsafe_d, -instance.unsafe_d
    cols = list(instance.obs_columns)
    init = (np.array(instance.initial_lo)[cols], np.array(instance.initial_hi)[cols])
    return [(right_lo, hi.copy()), (lo.copy(), left_hi)], [init]


def hidden_vertices(box: tuple[tuple[float, ...], tuple[float, ...]]) -> np.ndarray:
    """The 2^k vertices of a hidden box (rows)."""
    lo, hi = np.array(box[0]), np.array(box[1])
    bits = (np.arange(1 << lo.size)[:, None] >> np.arange(lo.size)[None, :]) & 1
    return np.where(bits == 1, hi, lo)  # type: ignore[no-any-return]


def check_control_margin(margin: float) -> None:
    """``control_margin`` is a share of each control's half-range, in [0, 1)."""
    if not 0.0 <= margin < 1.0:
        raise InputError(f"control_margin {margin} is not in [0, 1) (a share of the half-range)")


def perturbed_policies(instance: Instance, pol: Policy, margin: float) -> list[Policy]:
    """The policy, then (``margin`` > 0) the policy with its action moved by
    ``±margin·(high − low)/2`` in each control, one per corner of the 2^m signs, saturated to
    the action box."""
    check_control_margin(margin)
    if margin == 0:
        return [pol]
    low, high = instance.action_low, instance.action_high
    half = 0.5 * (high - low)
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=low.size)))

    def moved(sign: np.ndarray) -> Policy:
        def act(x: np.ndarray, k: np.ndarray) -> np.ndarray:
            return np.clip(pol(x, k) + margin * sign * half, low, high)  # type: ignore[no-any-return]

        return act

    return [pol, *(moved(c) for c in corners)]


def observed_successors(
    instance: Instance,
    pol: Policy,
    full: np.ndarray,
    over: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
    control_margin: float = 0.0,
) -> np.ndarray:
    """Successor observations of full states, one per extreme curvature (shape (N, 2, d));
    with ``over`` (a hidden box), one per curvature and vertex of the box, the hidden part of
    each state replaced by the vertex (shape (N, 2·2^k, d)); with ``control_margin``, those
    of every policy of :func:`perturbed_policies` side by side (1 + 2^m times as many)."""
    pols = perturbed_policies(instance, pol, control_margin)
    if over is None or not instance.hidden:
        return np.concatenate(
            [instance.observe(successors(instance, q, full)) for q in pols], axis=1
        )
    parts = []
    for h in hidden_vertices(over):
        x = full.copy()
        x[:, list(instance.hidden_columns)] = h
        parts += [instance.observe(successors(instance, q, x)) for q in pols]
    return np.concatenate(parts, axis=1)


def prepare_data(
    cfg: BarrierConfig, instance: Instance, block: dict[str, Any], rng: np.random.Generator
) -> tuple[TrainingSet, np.ndarray, dict[str, Any], np.ndarray]:
    """X_s (with successors), X_u by kNN, plus anchors: initial-set states (safe, with
    successors) and domain-face states (unsafe); the held-out safe rollout states (full); and
    the recorded full states of X_s (the nearest-neighbour synthesis' data)."""
    pol = controller(block, instance)
    t0 = time.perf_counter()
    starts = None
    if cfg.initial_surface_rollouts:
        starts = initial_surface_points(instance, cfg.initial_surface_rollouts, cfg.seed, 0x5AF)
    xs, stats = safe_states(rng, instance, pol, cfg.safe, starts=starts)
    t1 = time.perf_counter()
    xu, knn_rounds = sample_unsafe(
        rng, instance.observe(xs), instance.lo, instance.hi, cfg.n_unsafe, m=cfg.knn_m, k=cfg.knn_k
    )
    t2 = time.perf_counter()
    init = rng.uniform(
        instance.initial_lo, instance.initial_hi, size=(cfg.anchors, instance.n_states)
    )
    faces = _face_points(rng, instance, cfg.anchors)
    boxes = _unsafe_box_points(rng, instance, cfg.anchors)
    if cfg.initial_surface:
        init = np.concatenate(
            [init, initial_surface_points(instance, cfg.initial_surface, cfg.seed)]
        )
    safe = np.concatenate([xs, init])
    ts = TrainingSet(
        instance.observe(safe),
        observed_successors(instance, pol, safe, cfg.lie_over_hidden, cfg.control_margin),
        np.concatenate([xu, faces, boxes]),
        instance.dt,
        initial=instance.observe(init) if cfg.initial_weight else None,
        unsafe_boxes=boxes if cfg.unsafe_weight else None,
        faces=faces if cfg.face_weight else None,
    )
    holdout, holdout_failed = holdout_states(rng, instance, pol, cfg.safe)
    recorded = xs
    if cfg.synthesis_rollouts and cfg.synthesis_init is not None:
        wide = SafeConfig(
            n_safe=10**9,
            trajectories=cfg.synthesis_rollouts,
            steps=cfg.safe.steps,
            stride=cfg.safe.stride,
            bins=cfg.safe.bins,
            per_bin=cfg.synthesis_per_bin,
            init_low=cfg.synthesis_init[0],
            init_high=cfg.synthesis_init[1],
        )
        extra, _ = safe_states(rng, instance, pol, wide, skip=cfg.synthesis_skip)
        recorded = np.concatenate([xs, extra])
    t3 = time.perf_counter()
    stats |= {
        "n_safe_rollout_states": int(xs.shape[0]),
        "n_unsafe_knn": int(xu.shape[0]),
        "knn_rounds": knn_rounds,
        "anchors_initial": int(init.shape[0]),
        "anchors_faces": cfg.anchors,
        "anchors_unsafe_boxes": cfg.anchors,
        "holdout_states": int(holdout.shape[0]),
        "holdout_failed_rollouts": holdout_failed,
        "seconds_safe_rollouts": round(t1 - t0, 2),
        "seconds_knn": round(t2 - t1, 2),
        "seconds_transitions_holdout": round(t3 - t2, 2),
    }
    if recorded is not xs:
        stats["recorded_for_synthesis"] = int(recorded.shape[0])
    return ts, holdout, stats, recorded


def _load_net(net: Any, block: dict[str, Any]) -> None:
    import torch

    with torch.no_grad():
        net.hidden.weight.copy_(torch.tensor(block["layers"][0]["weights"]))
        net.hidden.bias.copy_(torch.tensor(block["layers"][0]["bias"]))
        net.out.weight.copy_(torch.tensor(block["layers"][1]["weights"]))
        net.out.bias.copy_(torch.tensor(block["layers"][1]["bias"]))


@dataclass
class BarrierRun:
    candidate: dict[str, Any]
    data: bytes
    best_round: int
    rounds: list[dict[str, Any]]
    stage_seconds: dict[str, float]
    final: Any  # abfcert.api.Certificate of the final full check (or None)
    prepare_stats: dict[str, Any]
    final_sampled: Any = None  # the sampled-mode estimate of the same candidate (or None)


@dataclass
class _Builder:
    """Builds each round's candidate: for a barrier over observed dimensions, with the hidden
    box H chosen from the recorded states near that round's {B = 0} and every recorded full
    state."""

    cfg: BarrierConfig
    instance: Instance
    block: dict[str, Any]
    holdout: np.ndarray
    recorded: np.ndarray
    name: str
    prov: dict[str, Any]
    trajectories: list[dict[str, Any]] = field(default_factory=list)

    def build(self, bblock: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
        inst = self.instance
        extra: dict[str, Any] = {}
        info: dict[str, Any] = {}
        if inst.hidden:
            hb = choose_box(inst, bblock, self.recorded, self.cfg.hidden_box)
            if self.cfg.lie_over_hidden is not None:  # the box trained against
                lo, hi = (np.array(v) for v in self.cfg.lie_over_hidden)
            else:
                lo, hi = hb.lo, hb.hi
            # every recorded state (the sampled mode's synthesis must find the nearest one to
            # any boundary cell, which may lie beyond the data); H is chosen from those near
            # {B = 0}, and the share of *those* outside H is logged
            extra = {
                "hidden": (lo, hi),
                "full_states": self.recorded,
                "full_states_limit": self.cfg.full_states_limit,
            }
            near_h = hb.near[:, list(inst.hidden_columns)]
            info = {
                "hidden_box": {"lo": lo.tolist(), "hi": hi.tolist()},
                "recorded_near_zero_level": 0 if hb.fallback else int(hb.near.shape[0]),
                "hidden_outside_share": float(outside(near_h, lo, hi).mean())
                if near_h.shape[0]
                else None,
            }
        if self.cfg.sampled_constants and (inst.hidden or self.block.get("kind") == "external"):
            extra["sampled_constants"] = dict(self.cfg.sampled_constants)
        cand = cbuild.build(
            inst,
            self.block,
            bblock,
            name=self.name,
            holdout=self.holdout,
            provenance=self.prov,
            hold_dt=self.cfg.hold_dt,
            precision=self.cfg.precision,
            **extra,
        )
        if self.trajectories:
            cand["samples"]["trajectories"] = self.trajectories
        return cand, info


def run_barrier(
    cfg: BarrierConfig,
    block: dict[str, Any],
    run: RunFolder,
    *,
    instance: Instance = KINEMATIC,
    resume: bool = False,
    final_check: bool = True,
    show_progress: bool = True,
    name: str = "kinematic-sac-barrier",
    command: str = "",
    source: TransitionSource | None = None,
) -> BarrierRun:
    """The barrier pipeline on a fixed policy; every round's candidate is kept in ``run``.

    ``source`` replaces the built-in equations as the supplier of data and transitions (a
    black-box simulator: safe states, successors of synthesized states, trajectories and the
    sampled mode's answers); its final check is the sampled estimate alone (the candidate's
    equations are then a nominal model the estimate never reads)."""
    import torch

    torch.set_num_threads(1)
    check_control_margin(cfg.control_margin)  # before the sampling, not minutes into it
    if source is not None and cfg.control_margin:
        raise InputError("control_margin needs the model's own policy, not an external source")
    stages: dict[str, float] = {}
    if cfg.speed_check and instance.speed in instance.dims:
        caps = speed_cap_signs(block, instance)
        worst = min(caps["accel_positive_at_v_min"], caps["accel_negative_at_v_max"])
        say(
            f"speed caps: a > 0 on {caps['accel_positive_at_v_min']:.1%} of v = {instance.domain_lo[2]:g}, "
            f"a < 0 on {caps['accel_negative_at_v_max']:.1%} of v = {instance.domain_hi[2]:g}"
        )
        if worst < SPEED_CAP_SHARE:
            raise InputError(
                "the policy's acceleration does not point back into the domain on the speed-cap "
                "planes, so no barrier can close in v (retrain the policy, or pass --no-speed-check)"
            )
    policy_hash = hashlib.sha256(json.dumps(block, sort_keys=True).encode()).hexdigest()
    rng = np.random.default_rng(cfg.seed)
    t = time.perf_counter()
    if resume and run.has("data.npz"):
        old = run.read_json("config.json")
        if old.get("policy_sha256") != policy_hash:
            raise InputError(f"{run.path} was made with another policy; use a new --run-dir")
        arr = run.load_arrays("data.npz")
        ts = TrainingSet(
            arr["safe"],
            arr["successors"],
            arr["unsafe"],
            float(arr["dt"]),
            initial=arr.get("initial"),
            unsafe_boxes=arr.get("unsafe_boxes"),
            faces=arr.get("faces"),
        )
        holdout = arr["holdout"]
        recorded = arr["recorded"] if "recorded" in arr else arr["safe"]
        prep = old.get("prepare", {})
    else:
        say("sampling: safe rollouts, kNN unsafe states, transitions, held-out rollouts")
        if source is not None:
            ts, holdout, prep, recorded = source.prepare(cfg, instance, rng)
        else:
            ts, holdout, prep, recorded = prepare_data(cfg, instance, block, rng)
        run.write_json(
            "config.json",
            {
                "config": cfg.to_json(),
                "policy_sha256": policy_hash,
                "prepare": prep,
                "command": command,
            },
        )
        arrays = {
            "safe": ts.safe,
            "successors": ts.successors,
            "unsafe": ts.unsafe,
            "dt": np.array(ts.dt),
            "holdout": holdout,
        }
        if instance.hidden:
            arrays["recorded"] = recorded
        for key in ANCHOR_KEYS:
            if getattr(ts, key) is not None:
                arrays[key] = getattr(ts, key)
        run.save_arrays("data.npz", **arrays)
    stages["sampling"] = round(time.perf_counter() - t, 2)
    synth = Synthesizer(instance, recorded)

    net = make_net(instance.lo, instance.hi, cfg.hidden, seed=cfg.seed)
    history = run.rounds() if resume else []
    start = 0
    if history:
        start = history[-1]["round"] + 1
        _load_net(net, run.read_json(run.round_candidate(history[-1]["round"]).name)["barrier"])
        arr = (
            run.load_arrays(f"data_round_{history[-1]['round']:03d}.npz")
            if run.has(f"data_round_{history[-1]['round']:03d}.npz")
            else None
        )
        if arr is not None:
            ts = TrainingSet(
                arr["safe"],
                arr["successors"],
                arr["unsafe"],
                ts.dt,
                arr.get("boundary"),
                arr.get("boundary_successors"),
                initial=arr.get("initial", ts.initial),
                unsafe_boxes=arr.get("unsafe_boxes", ts.unsafe_boxes),
                faces=arr.get("faces", ts.faces),
            )
    if source is not None:
        successors_of = source.successors
        trajectories = source.trajectories()
    else:
        pol = controller(block, instance)

        def successors_of(
            full: np.ndarray, over: tuple[tuple[float, ...], tuple[float, ...]] | None
        ) -> np.ndarray:
            return observed_successors(instance, pol, full, over, cfg.control_margin)

        trajectories = _trajectories(cfg, instance, pol, _label(block))
    if cfg.lie_band:
        band = np.random.default_rng([cfg.seed, 1]).uniform(
            instance.lo, instance.hi, size=(cfg.lie_band, instance.lo.size)
        )
        ts = replace(
            ts, band=band, band_successors=successors_of(synth.full(band), cfg.lie_over_hidden)
        )
    band_loss = (
        BandLoss(cfg.lie_band_width, cfg.lie_band_weight, cfg.lie_band_margin)
        if cfg.lie_band
        else None
    )
    initial_loss = (
        AnchorLoss(cfg.initial_weight, cfg.initial_margin) if cfg.initial_weight else None
    )
    unsafe_loss = AnchorLoss(cfg.unsafe_weight, cfg.unsafe_margin) if cfg.unsafe_weight else None
    face_loss = AnchorLoss(cfg.face_weight, cfg.face_margin) if cfg.face_weight else None
    prov = {
        "command": command,
        "seeds": {"barrier": cfg.seed},
        "versions": versions(),
        "settings": {
            **_flat(cfg.to_json()),
            "policy_sha256": policy_hash,
            "grid": json.dumps(list(instance.grid)),
        },
    }
    builder = _Builder(cfg, instance, block, holdout, recorded, name, prov, trajectories)
    # the rounds' quick check: the sampled mode when hidden states or an external controller
    # leave nothing to bound (a black-box source has both)
    external = block.get("kind") == "external"
    loop_mode = cfg.loop_check if instance.hidden or external else "interval"
    if external and (loop_mode != "sampled" or source is None):
        raise InputError(
            "an external controller is estimated in the sampled mode only: its rounds need "
            "loop_check = sampled and a transition source that runs it"
        )
    best = min(history, key=_rank) if history else None
    best_unc = min((e["uncertified"] for e in history), default=None)
    stale = 0
    t_rounds = time.perf_counter()
    train_first = 0.0
    with (
        QuickChecker(
            instance.lo,
            instance.hi,
            instance.grid,
            workers=cfg.workers,
            answer=None if source is None else source.answer,
            refine_sample=cfg.refine_sample,
            refine_leaves=cfg.refine_leaves,
            seed=cfg.seed,
            worst_signs=cfg.worst_signs,
        ) as qc,
        bar("adversarial rounds", cfg.max_rounds + 1, enabled=show_progress) as b,
    ):
        qc.set_cells(*sign_boxes(instance))
        b.update(completed=start)
        for r in range(start, cfg.max_rounds + 1):
            t0 = time.perf_counter()
            steps, lr = (cfg.first_steps, cfg.lr) if r == 0 else (cfg.round_steps, cfg.round_lr)
            loss = train(
                net,
                ts,
                cfg.weights,
                steps,
                lr,
                batch=cfg.batch,
                seed=cfg.seed + r,
                band=band_loss,
                initial=initial_loss,
                unsafe_boxes=unsafe_loss,
                faces=face_loss,
            )
            t1 = time.perf_counter()
            bblock = barrier_block(net, instance.dims)
            cand, hidden_info = builder.build(bblock)
            data = cbuild.to_bytes(cand)
            run.round_candidate(r).write_bytes(data)
            q = qc.run(data, bblock, loop_mode)
            t2 = time.perf_counter()
            entry = {
                "round": r,
                "wall_seconds": 0.0,
                "train_seconds": round(t1 - t0, 2),
                "check_seconds": round(t2 - t1, 2),
                "epsilon": q.epsilon,
                "per_class": q.per_class,
                "verdict_value": q.verdict_value,
                "boundary": q.boundary,
                "certified": q.certified,
                "certified_with_zero": q.certified_with_zero,
                "uncertified": q.uncertified,
                "enclosure_failed": q.enclosure_failed,
                "n_safe": int(ts.safe.shape[0]),
                "n_unsafe": int(ts.unsafe.shape[0]),
                "loss": loss,
            }
            if instance.hidden:
                entry["loop_check"] = loop_mode
                entry |= hidden_info
            if r == 0:
                train_first = t1 - t0
            entry["sign_failures"] = int(
                q.enclosure_failed + q.must_be_unsafe.shape[0] + q.must_be_safe.shape[0]
            )
            if q.sign_wrong is not None:
                entry["sign_wrong"] = list(q.sign_wrong)  # must be unsafe, must be safe
            probed = np.empty((0, instance.lo.size))
            if cfg.initial_probe:
                probed, entry["initial_wrong"] = _probe_initial(net, instance, cfg, r)
            probed_u = np.empty((0, instance.lo.size))
            if cfg.unsafe_probe:
                probed_u, entry["unsafe_wrong"] = _probe_unsafe(net, instance, cfg, r)
            probed_f = np.empty((0, instance.lo.size))
            if cfg.face_probe:
                probed_f, entry["face_wrong"] = _probe_faces(net, instance, cfg, r)
            if cfg.side_check:
                sw = side_witnesses(
                    data,
                    net,
                    points=cfg.side_check,
                    margins=(cfg.face_margin, cfg.unsafe_margin, cfg.initial_margin),
                    cap=cfg.max_counterexamples,
                )
                entry |= {
                    "side_unproved": sw.unproved,
                    "side_wrong": sw.enclosure_wrong + sw.separation_wrong,
                    "enclosure_unproved": sw.enclosure_unproved,
                    "separation_unproved": sw.separation_unproved,
                    "side_seconds": sw.seconds,
                }
                probed = np.concatenate([probed, sw.initial])
                probed_u = np.concatenate([probed_u, sw.unsafe])
                probed_f = np.concatenate([probed_f, sw.faces])
            violations = q.uncertified + entry["sign_failures"]
            if best_unc is None or violations < best_unc:
                best_unc, stale = violations, 0
            else:
                stale += 1
            if best is None or _rank(entry) < _rank(best):
                best = entry
                run.write_json("best.json", {"round": r, "verdict_value": q.verdict_value})
            done = r >= cfg.max_rounds or (r >= 1 and stale >= cfg.patience)
            cx = _limit(rng, q.counterexamples, cfg.max_counterexamples)
            lab = relabel(cx, ts.safe, ts.unsafe, instance.lo, instance.hi, k=cfg.knn_k)
            # worst_signs orders them worst first: keep the head, not a random pick
            pick = _head if cfg.worst_signs else _limit
            neg = pick(rng, q.must_be_unsafe, cfg.max_counterexamples)
            pos = pick(rng, q.must_be_safe, cfg.max_counterexamples)
            entry["added_safe"], entry["added_unsafe"] = (
                int(lab.sum()) + pos.shape[0],
                int((~lab).sum()) + neg.shape[0],
            )
            if not done:
                new_safe = np.concatenate([cx[lab], pos])
                full = synth.full(new_safe)
                bnd = cx[~lab] if cfg.lie_on_counterexamples else np.empty((0, cx.shape[1]))
                ts = ts.add(
                    new_safe,
                    successors_of(full, cfg.lie_over_hidden),
                    np.concatenate([cx[~lab], neg]),
                    bnd,
                    successors_of(synth.full(bnd), cfg.lie_over_hidden) if bnd.shape[0] else None,
                    probed,
                    probed_u,
                    probed_f,
                )
                entry["added_initial"] = int(probed.shape[0])
                entry["added_unsafe_boxes"] = int(probed_u.shape[0])
                entry["added_faces"] = int(probed_f.shape[0])
                arrays = {"safe": ts.safe, "successors": ts.successors, "unsafe": ts.unsafe}
                for key in ANCHOR_KEYS:
                    if getattr(ts, key) is not None:
                        arrays[key] = getattr(ts, key)
                if ts.boundary is not None and ts.boundary_successors is not None:
                    arrays |= {
                        "boundary": ts.boundary,
                        "boundary_successors": ts.boundary_successors,
                    }
                run.save_arrays(f"data_round_{r:03d}.npz", **arrays)
            entry["wall_seconds"] = round(time.perf_counter() - t0, 2)
            run.log_round(entry)
            history.append(entry)
            b.advance()
            msg = (
                f"round {r}: ε {_pct(q.epsilon)} (worst class {_pct(q.verdict_value)}), {q.uncertified} uncertified of "
                f"{q.boundary} boundary cells, {entry['sign_failures']} sign failures, {entry['wall_seconds']:.0f} s"
            )
            b.update(info=msg)
            say(msg)
            if done:
                break
    stages["first_training"] = round(train_first, 2)
    stages["rounds"] = round(time.perf_counter() - t_rounds - train_first, 2)
    assert best is not None
    best_r = int(best["round"])
    cand = json.loads(run.round_candidate(best_r).read_text())
    final = final_sampled = None
    if final_check and source is not None:
        t = time.perf_counter()
        say(f"sampled-mode estimate of round {best_r} ({source.name})")
        final_sampled = source.final(cbuild.to_bytes(cand), cfg.workers)
        stages["final_sampled_check"] = round(time.perf_counter() - t, 2)
        sv = final_sampled.predicate.epsilon.verdict_value
        cand["claims"] = {
            "epsilon": sv,
            "certified_percent": None if sv is None else 100.0 * (1.0 - sv),
            "verdict": final_sampled.predicate.verdict.klass,
            "notes": f"sampled-mode estimate ({source.name}); round {best_r} of {len(history) - 1}",
        }
    elif final_check:
        import abfcert
        from abfcert.api import build_settings

        if instance.hidden and cand["mode"].get("sampled") is not None:
            from abfcert.learn.quickcheck import sampled_check

            t = time.perf_counter()
            say(f"sampled-mode estimate of round {best_r} (equations driver)")
            final_sampled = sampled_check(cbuild.to_bytes(cand), cfg.workers)
            stages["final_sampled_check"] = round(time.perf_counter() - t, 2)
        t = time.perf_counter()
        say(f"final check of round {best_r} (depth {cfg.final_depth}, {cfg.workers} workers)")
        final = abfcert.check(
            cbuild.to_bytes(cand),
            settings=build_settings(depth=cfg.final_depth, workers=cfg.workers),
        )
        stages["final_check"] = round(time.perf_counter() - t, 2)
        pred = final.predicate
        vv = pred.epsilon.verdict_value
        notes = f"trainer's own full check (interval mode, depth {cfg.final_depth}); round {best_r} of {len(history) - 1}"
        if final_sampled is not None:
            sv = final_sampled.predicate.epsilon.verdict_value
            sp = "n/a" if sv is None else f"{100.0 * (1.0 - sv):.2f} %"
            notes += f"; sampled-mode estimate (equations driver): {sp} certified"
        cand["claims"] = {
            "epsilon": vv,
            "certified_percent": None if vv is None else 100.0 * (1.0 - vv),
            "verdict": pred.verdict.klass,
            "notes": notes,
        }
    data = cbuild.to_bytes(cand)
    return BarrierRun(cand, data, best_r, history, stages, final, prep, final_sampled)


def _trajectories(
    cfg: BarrierConfig, instance: Instance, pol: Policy, label: str = "neural"
) -> list[dict[str, Any]]:
    """``cfg.trajectories`` closed-loop rollouts of 6 s from the initial set on random tracks
    (their own seeded generator: the pipeline's draws do not move), every 5th state over the
    barrier's dimensions — the report draws them against the barrier (paper Fig. 4b)."""
    from abfcert.learn.rollouts import rollout
    from abfcert.learn.tracks import random_tracks

    if cfg.trajectories <= 0:
        return []
    rng = np.random.default_rng([cfg.seed, 4])
    n = cfg.trajectories
    x0 = rng.uniform(instance.initial_lo, instance.initial_hi, size=(n, instance.n_states))
    r = rollout(instance, pol, x0, 600, tracks=random_tracks(rng, n, instance.kappa))
    out = []
    for i in range(n):
        keep = r.alive[::5, i]
        pts = instance.observe(r.states[::5, i][keep])
        out.append(
            {
                "controller": label,
                "dims": list(instance.dims),
                "points": [[float(v) for v in p] for p in pts],
            }
        )
    return out


def _label(block: dict[str, Any]) -> str:
    """The controller's name on its recorded trajectories: neural, or the analytic law's."""
    if block.get("kind") != "analytic":
        return "neural"
    return str(block.get("name", "analytic")).split(" ")[0][:100]


def _probe_initial(
    net: Any, instance: Instance, cfg: BarrierConfig, r: int
) -> tuple[np.ndarray, int]:
    """Round ``r``'s probe of the initial box (its vertices and ``cfg.initial_probe`` fresh
    surface points, a stream of their own): the observations where float B < m_i, worst
    first (at most ``cfg.max_counterexamples``), and how many have B < 0."""
    x = instance.observe(initial_surface_points(instance, cfg.initial_probe, cfg.seed, 0x9B00 + r))
    return worst_points(net, x, 1.0, cfg.initial_margin, cfg.max_counterexamples)


def _probe_unsafe(
    net: Any, instance: Instance, cfg: BarrierConfig, r: int
) -> tuple[np.ndarray, int]:
    """Round ``r``'s probe of the unsafe boxes (``cfg.unsafe_probe`` fresh points, half of
    them on the inner faces |d_e| = d_u, a stream of their own): the points where float
    B > −m_o, worst first (at most ``cfg.max_counterexamples``), and how many have B ≥ 0."""
    rng = np.random.default_rng((cfg.seed, 0xB0C5 + r))
    x = _unsafe_box_points(rng, instance, cfg.unsafe_probe)
    j = instance.dims.index("d_e")
    face = rng.random(x.shape[0]) < 0.5
    x[face, j] = np.sign(x[face, j]) * instance.unsafe_d
    return worst_points(net, x, -1.0, cfg.unsafe_margin, cfg.max_counterexamples)


def _probe_faces(
    net: Any, instance: Instance, cfg: BarrierConfig, r: int
) -> tuple[np.ndarray, int]:
    """Round ``r``'s probe of the domain's faces (``cfg.face_probe`` fresh uniform points on
    ∂D, a stream of their own): the points where float B > −m_f, worst first (at most
    ``cfg.max_counterexamples``), and how many have B ≥ 0 (the enclosure rule's failures)."""
    x = _face_points(np.random.default_rng((cfg.seed, 0xFACE + r)), instance, cfg.face_probe)
    return worst_points(net, x, -1.0, cfg.face_margin, cfg.max_counterexamples)


def _rank(e: dict[str, Any]) -> tuple[int, float]:
    """The quick check's largest per-class ε plus the share of sign failures (prescribed-sign
    cells not proved without refinement); smaller is better. Refinement in the final check
    usually settles both, so neither is a veto. Before both, with ``worst_signs``: the
    prescribed-sign cells where float B has the wrong sign at a point (``sign_wrong``), which
    no refinement settles: the check proves such a failure and rejects the candidate whatever
    its ε (in 5-D they fall over many rounds while the estimated ε rises); with
    ``initial_probe``, ``unsafe_probe`` and ``face_probe``, the probes' points where float B
    has the wrong sign with them (the cells' centres and random points rarely meet the box's
    corners); with ``side_check``, the cells the check's own side proofs leave unproved
    (each rejects the candidate)."""
    vv = e["verdict_value"]
    share = e.get("sign_failures", 0) / max(1, e["boundary"])
    wrong = int(sum(e.get("sign_wrong", ())))
    wrong += sum(int(e.get(f"{k}_wrong", 0)) for k in ("initial", "unsafe", "face"))
    wrong += int(e.get("side_unproved", 0))
    return wrong, (1.0 if vv is None else float(vv)) + share


def _limit(rng: np.random.Generator, x: np.ndarray, n: int) -> np.ndarray:
    return x if x.shape[0] <= n else x[rng.choice(x.shape[0], n, replace=False)]


def _head(rng: np.random.Generator, x: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` rows (``rng`` unused: the same call shape as :func:`_limit`)."""
    return x[:n]


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.2f} %"


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out |= _flat(v, key + ".")
        elif isinstance(v, list | tuple):
            out[key] = json.dumps(list(v))
        else:
            out[key] = v
    return out


__all__ = ["BarrierConfig", "BarrierRun", "prepare_data", "replace", "run_barrier"]
_ = Path
