"""``abfcert export vnnlib``: the cells a certificate left open, as a VNN-COMP benchmark.

The directory::

    instances.csv          onnx path, vnnlib path, timeout (s) — one row per cell, no header
    onnx/lie.onnx          (L_f B, B) over [cell dims, hidden states, disturbances, signals]
    vnnlib/cell_<k>.vnnlib "x in cell k, w in W, … and the condition fails" (unsat = certified)
    manifest.json          what every input and output means, and each cell's box and status

One graph serves every cell (only the input box changes). The directory is built under a
temporary name beside the target and renamed into place at the end, so a failed export
leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from abfcert.attest import write_atomic
from abfcert.check.problem import compile_candidate
from abfcert.errors import InputError
from abfcert.exchange.lie_graph import LieGraph, lie_graph
from abfcert.exchange.policy import Saturation
from abfcert.exchange.selection import Selection
from abfcert.exchange.vnnlib import property_text
from abfcert.schema import sha256_hex

MANIFEST_VERSION = "abfcert/vnnlib-export/v1"
ONNX_NAME = "onnx/lie.onnx"


@dataclass(frozen=True)
class Exported:
    directory: Path
    cells: int
    graph: LieGraph


def export_vnnlib(
    sel: Selection,
    certificate: bytes,
    out: Path,
    *,
    timeout: float,
    zero_crossing: bool = True,
    saturation: Saturation = "minmax",
) -> Exported:
    """Write the benchmark directory ``out`` for the selected cells."""
    _check_target(out)
    p = compile_candidate(sel.candidate)
    graph = lie_graph(p, batch=1, saturation=saturation)
    tau = float.fromhex(sel.predicate.settings.tau_hex)
    gamma = p.gamma is not None
    width = len(str(max(sel.grid.n_cells - 1, 0)))
    lo, hi = sel.grid.boxes(sel.cells)
    multi = np.stack(sel.grid.multi_index(sel.cells), axis=1).reshape(-1, p.n_dims)
    # ASCII only: some VNN-LIB readers open the files in the platform's default encoding
    claim = (
        "L_f B + gamma*B > tau where B >= 0 in the cell"
        if gamma
        else ("L_f B > tau where B = 0 in the cell" if zero_crossing else "L_f B > tau in the cell")
    )
    header = [
        f"abfcert: candidate sha256 {sel.predicate.candidate.sha256}",
        f"certificate sha256 {sha256_hex(certificate)}; tau = {tau!r} ({tau.hex()})",
        "unsat means: for every disturbance, hidden state and signal in its interval, " + claim,
        "Y_0 = L_f B" + (" + gamma*B" if gamma else "") + ", Y_1 = B; graph " + ONNX_NAME,
    ]
    tmp = out.parent / f".{out.name}.{secrets.token_hex(6)}.tmp"
    try:
        (tmp / "onnx").mkdir(parents=True)
        (tmp / "vnnlib").mkdir()
        write_atomic(tmp / ONNX_NAME, graph.serialized())
        rows, cells = [], []
        for k, flat in enumerate(sel.cells):
            name = f"vnnlib/cell_{int(flat):0{width}d}.vnnlib"
            text = property_text(
                graph.variables,
                lo[k],
                hi[k],
                tau=tau,
                gamma=gamma,
                zero_crossing=zero_crossing,
                comments=[*header, f"cell {int(flat)} {list(map(int, multi[k]))}: {sel.status[k]}"],
            )
            write_atomic(tmp / name, text.encode())
            rows.append(f"{ONNX_NAME},{name},{_seconds(timeout)}")
            cells.append(
                {
                    "cell": int(flat),
                    "index": [int(i) for i in multi[k]],
                    "status": sel.status[k],
                    "lo": [float(x) for x in lo[k]],
                    "hi": [float(x) for x in hi[k]],
                    "vnnlib": name,
                }
            )
        write_atomic(tmp / "instances.csv", "".join(r + "\n" for r in rows).encode())
        manifest = _manifest(sel, certificate, graph, tau, gamma, zero_crossing, saturation, claim)
        manifest["cells"] = cells
        write_atomic(tmp / "manifest.json", (json.dumps(manifest, indent=1) + "\n").encode())
        _install(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmp)
        raise
    return Exported(out, int(sel.cells.size), graph)


def _seconds(t: float) -> str:
    return str(int(t)) if float(t).is_integer() else repr(float(t))


def _check_target(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"refusing to write into {out}: it exists and is not an empty directory")
    if not out.parent.is_dir():
        raise InputError(f"cannot write {out}: {out.parent} is not a directory")


def _install(tmp: Path, out: Path) -> None:
    _check_target(out)  # again, just before the rename
    try:
        os.replace(tmp, out)  # an empty target directory is replaced atomically
    except OSError as exc:
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from exc


def _manifest(
    sel: Selection,
    certificate: bytes,
    graph: LieGraph,
    tau: float,
    gamma: bool,
    zero_crossing: bool,
    saturation: str,
    claim: str,
) -> dict[str, object]:
    pred = sel.predicate
    return {
        "format": MANIFEST_VERSION,
        "candidate": {"name": sel.candidate.name, "sha256": pred.candidate.sha256},
        "certificate": {
            "sha256": sha256_hex(certificate),
            "verdict": f"{pred.verdict.evidence} {pred.verdict.klass}",
        },
        "graph": ONNX_NAME,
        "inputs": [
            {"index": i, "name": v.name, "kind": v.kind, "lo": v.lo, "hi": v.hi}
            for i, v in enumerate(graph.variables)
        ],
        "outputs": [
            {"index": 0, "name": "L_f B + gamma B" if gamma else "L_f B"},
            {"index": 1, "name": "B"},
        ],
        "tau": tau,
        "tau_hex": tau.hex(),
        "condition": "gamma" if gamma else "boundary",
        "zero_crossing": bool(zero_crossing and not gamma),
        "saturation": saturation,
        "unsat_means": claim,
        "rounded_constants": list(graph.rounded),
        "selected": len(sel.cells),
        "available": sel.available,
    }
