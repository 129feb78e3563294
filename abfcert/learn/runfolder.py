"""A run folder: everything needed to inspect or resume a barrier run.

::

    <run>/config.json        the configuration (and the policy's controller block hash)
    <run>/data.npz           X_s, successors, X_u, held-out states (np.savez, no pickle)
    <run>/rounds.jsonl       one JSON line per adversarial round (wall time, ε, counts)
    <run>/round_NNN.json     that round's candidate
    <run>/best.json          pointer to the best round so far
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


class RunFolder:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)

    def write_json(self, name: str, doc: Any) -> Path:
        p = self.path / name
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(json.dumps(doc, allow_nan=False, indent=1) + "\n")
        tmp.replace(p)
        return p

    def read_json(self, name: str) -> Any:
        return json.loads((self.path / name).read_text())

    def has(self, name: str) -> bool:
        return (self.path / name).is_file()

    def save_arrays(self, name: str, **arrays: np.ndarray) -> None:
        tmp = self.path / (name + ".tmp.npz")
        np.savez(tmp, **arrays)
        tmp.replace(self.path / name)

    def load_arrays(self, name: str) -> dict[str, np.ndarray]:
        with np.load(self.path / name, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}

    def log_round(self, entry: dict[str, Any]) -> None:
        with (self.path / "rounds.jsonl").open("a") as fh:
            fh.write(json.dumps(entry, allow_nan=False) + "\n")

    def rounds(self) -> list[dict[str, Any]]:
        p = self.path / "rounds.jsonl"
        if not p.is_file():
            return []
        return [json.loads(line) for line in p.read_text().splitlines() if line.strip()]

    def round_candidate(self, r: int) -> Path:
        return self.path / f"round_{r:03d}.json"
