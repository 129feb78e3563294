"""The hostile-input corpus (issue #10): every case a newcomer or a hostile user tried, as
candidate bytes plus the CLI arguments, and what must come out. Shared by
``test_hostile_corpus.py`` and ``benchmarks/hostile_inputs.py``."""

from __future__ import annotations

import copy
import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from builders import custom_candidate, layer, stable_linear_2d
from cases import kinematic_stanley

HUGE = 1e308
SUBNORMAL = 5e-324


@dataclass(frozen=True)
class Case:
    """``data``: the candidate bytes; ``args``: extra CLI arguments (``{out}``, ``{cand}``,
    ``{dir}`` are substituted); ``exits``: the allowed exit codes; ``needle``: text the
    one-line error must contain (exit 2)."""

    name: str
    data: bytes
    args: tuple[str, ...] = ()
    exits: tuple[int, ...] = (0, 1, 2)
    needle: str = ""
    writes: bool = field(default=True)  # exit 0/1 writes the certificate


def _bytes(c: dict[str, Any]) -> bytes:
    return json.dumps(c).encode()


def small_stable() -> dict[str, Any]:
    return stable_linear_2d(12)


def mlp_controlled() -> dict[str, Any]:
    """ẋ = −x + u, ẏ = −y with u from a small ReLU network, tanh-squashed to [−1, 1]."""
    c = custom_candidate(
        equations={"x": "-x + 0.2*u", "y": "-y"},
        states=["x", "y"],
        barrier=small_stable()["barrier"],
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[12, 12],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        controller={
            "kind": "mlp",
            "inputs": [{"source": "x", "offset": 0.0, "scale": 2.0}, {"source": "y"}],
            "layers": [
                layer([[0.5, -0.3], [0.2, 0.4], [-0.6, 0.1]], [0.0, 0.1, -0.1], "relu"),
                layer([[-0.4, 0.3, 0.2]], [0.05], "identity"),
            ],
            "output": {"squash": "tanh", "low": [-1.0], "high": [1.0]},
            "controls": ["u"],
        },
        disturbances=[{"name": "w", "lo": -0.01, "hi": 0.01}],
    )
    c["system"]["equations"]["y"] = "-y + w"
    return c


def _numeric_paths(obj: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    if isinstance(obj, bool):
        return
    if isinstance(obj, float | int) and not isinstance(obj, bool):
        yield path
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _numeric_paths(v, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _numeric_paths(v, (*path, i))


def _set(c: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    out = copy.deepcopy(c)
    node: Any = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return out


def everywhere(base: dict[str, Any], prefix: str) -> list[Case]:
    """1e308, −1e308 and the smallest subnormal in every place a number is allowed."""
    out = []
    for path in _numeric_paths(base):
        where = ".".join(str(p) for p in path)
        for tag, v in (("1e308", HUGE), ("-1e308", -HUGE), ("subnormal", SUBNORMAL)):
            out.append(Case(f"{prefix}:{where}={tag}", _bytes(_set(base, path, v))))
    return out


def _weights(c: dict[str, Any], value: float) -> dict[str, Any]:
    out = copy.deepcopy(c)
    for lay in out["barrier"]["layers"]:
        lay["weights"] = [[value for _ in r] for r in lay["weights"]]
    return out


def named() -> list[Case]:
    """The cases of the issue, one by one."""
    st = small_stable()
    stable_bytes = _bytes(st)
    kin = kinematic_stanley((8, 8, 4))
    custom_kin = copy.deepcopy(kin)
    custom_kin["system"]["model"] = "custom"
    cases = [
        Case(
            "barrier weight 1e308",
            _bytes(_set(st, ("barrier", "layers", 0, "weights", 0, 0), HUGE)),
            exits=(0, 1),
        ),
        Case(
            "barrier weight 1e200",
            _bytes(_set(st, ("barrier", "layers", 0, "weights", 0, 0), 1e200)),
            exits=(0, 1),
        ),
        Case("all barrier weights 1e308", _bytes(_weights(st, HUGE)), exits=(0, 1)),
        Case(
            "barrier bias 1e308",
            _bytes(_set(st, ("barrier", "layers", 1, "bias", 0), HUGE)),
            exits=(0, 1),
        ),
        Case("domain bound 1e308", _bytes(_set(st, ("domain", "hi", 0), HUGE)), exits=(0, 1)),
        Case(
            "domain width overflows",
            _bytes(_set(_set(st, ("domain", "hi", 0), HUGE), ("domain", "lo", 0), -HUGE)),
            exits=(2,),
            needle="candidate.domain",
        ),
        Case(
            "equation literal 1e308*v*v",
            _bytes(_set(custom_kin, ("system", "equations", "v"), "1e308*v*v")),
            exits=(0, 1),
        ),
        Case(
            "built-in equation literal 1e308*v*v",
            _bytes(_set(kin, ("system", "equations", "v"), "1e308*v*v")),
            exits=(0, 1),
        ),
        Case(
            "parameter 1e308", _bytes(_set(kin, ("system", "parameters", "L"), HUGE)), exits=(0, 1)
        ),
        Case(
            "parameter L = 0",
            _bytes(_set(kin, ("system", "parameters", "L"), 0.0)),
            exits=(2,),
            needle="system.parameters.L",
        ),
        Case(
            "division by a vanishing divisor",
            _bytes(_set(kin, ("system", "equations", "v"), "d_e/(v-30)")),
            exits=(2,),
            needle="system.equations.v",
        ),
        Case(
            "NaN weight",
            stable_bytes.replace(b'"bias": [1.0]', b'"bias": [NaN]', 1),
            exits=(2,),
            needle="barrier.layers[1].bias[0]",
        ),
        Case(
            "Infinity bound",
            stable_bytes.replace(b'"hi": [2.0, 2.0]', b'"hi": [Infinity, 2.0]', 1),
            exits=(2,),
            needle="domain.hi[0]",
        ),
        Case(
            "1e400 literal",
            stable_bytes.replace(b'"hi": [2.0, 2.0]', b'"hi": [1e400, 2.0]', 1),
            exits=(2,),
            needle="domain.hi[0]",
        ),
        Case(
            "400-digit integer",
            stable_bytes.replace(b'"hi": [2.0, 2.0]', b'"hi": [2' + b"0" * 400 + b", 2.0]", 1),
            exits=(2,),
            needle="domain.hi[0]",
        ),
        Case(
            "subnormal weight",
            _bytes(_set(st, ("barrier", "layers", 0, "weights", 0, 0), SUBNORMAL)),
            exits=(2,),
            needle="barrier.layers[0]",
        ),
        Case(
            "deep nesting", b"[" * 100_000 + b"]" * 100_000, exits=(2,), needle="nested too deeply"
        ),
        Case(
            "deep object nesting",
            b'{"a":' * 50_000 + b"1" + b"}" * 50_000,
            exits=(2,),
            needle="nested too deeply",
        ),
        Case(
            "huge string",
            _bytes({**st, "name": "x" * 10_000_000}),
            exits=(2,),
            needle="candidate.name",
        ),
        Case(
            "huge equation",
            _bytes(_set(st, ("system", "equations", "x"), "x+" * 100_000 + "x")),
            exits=(2,),
            needle="system.equations.x",
        ),
        Case("byte-order mark", b"\xef\xbb\xbf" + stable_bytes, exits=(0,)),
        Case(
            "duplicate keys",
            b'{"name": "a", "name": "b"}',
            exits=(2,),
            needle="candidate has a duplicate key 'name'",
        ),
        Case(
            "control character",
            stable_bytes.replace(b'"name": "test"', b'"name": "te\x01st"', 1),
            exits=(2,),
            needle="Invalid control character at line",
        ),
        Case("truncated", stable_bytes[:150], exits=(2,), needle="not valid JSON"),
        Case("not UTF-8", b"\xff\xfe" + stable_bytes, exits=(2,), needle="UTF-8"),
        Case("empty file", b"", exits=(2,), needle="not valid JSON"),
        Case(
            "absurd grid",
            _bytes(_set(st, ("grid", "cells"), [1_000_000, 1_000_000])),
            exits=(2,),
            needle="grid",
        ),
        Case(
            "wrong dimensions",
            _bytes(_set(st, ("grid", "cells"), [12, 12, 12])),
            exits=(2,),
            needle="grid.cells",
        ),
        Case(
            "code in an equation",
            _bytes(_set(st, ("system", "equations", "x"), "__import__('os').system('id')")),
            exits=(2,),
            needle="system.equations.x",
        ),
        Case(
            "-o is the candidate",
            stable_bytes,
            ("-o", "{cand}"),
            exits=(2,),
            needle="overwrite the input",
        ),
        Case(
            "-o is a directory", stable_bytes, ("-o", "{dir}"), exits=(2,), needle="is a directory"
        ),
        Case(
            "-o in a missing directory",
            stable_bytes,
            ("-o", "{dir}/missing/c.json"),
            exits=(2,),
            needle="does not exist",
        ),
        Case(
            "--report in a missing directory",
            stable_bytes,
            ("--report", "{dir}/missing/r.html"),
            exits=(2,),
            needle="--report",
        ),
        Case(
            "--report is the certificate",
            stable_bytes,
            ("--report", "{out}"),
            exits=(2,),
            needle="another output",
        ),
        Case(
            "--require in one argument",
            stable_bytes,
            ("--require", "proved almost-barrier"),
            exits=(0,),
        ),
        Case(
            "--require with one word",
            stable_bytes,
            ("--require", "proved", "--epsilon-max", "0.5"),
            exits=(2,),
            needle="--require",
        ),
    ]
    return cases


def corpus() -> list[Case]:
    return named() + everywhere(small_stable(), "stable") + everywhere(mlp_controlled(), "mlp")
