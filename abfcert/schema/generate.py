"""Generate the JSON Schema files from the pydantic models (never hand-written)."""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import BaseModel

from abfcert.schema.candidate import Candidate
from abfcert.schema.certificate import Statement
from abfcert.schema.evaluation import Evaluation
from abfcert.schema.monitor import MonitorStatement
from abfcert.schema.transitions import QuerySet, TransitionSet

SCHEMAS: dict[str, type[BaseModel]] = {
    "candidate.schema.json": Candidate,
    "certificate.schema.json": Statement,
    "transitions.schema.json": TransitionSet,
    "queries.schema.json": QuerySet,
    "monitor.schema.json": MonitorStatement,
    "evaluation.schema.json": Evaluation,
}


def default_directory() -> Path:
    """``schemas/`` of the repository (next to the package)."""
    return Path(__file__).resolve().parents[2] / "schemas"


def render(model: type[BaseModel], name: str) -> str:
    schema = model.model_json_schema(by_alias=True, mode="validation")
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://abfcert.dev/schemas/{name}",
        **schema,
    }
    return json.dumps(schema, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def write_schemas(directory: Path | None = None, *, check_only: bool = False) -> list[str]:
    """Write (or, with ``check_only``, compare) every schema file; returns the names that
    differ from what is on disk."""
    d = directory or default_directory()
    changed = []
    for name, model in SCHEMAS.items():
        text = render(model, name)
        path = d / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            changed.append(name)
            if not check_only:
                d.mkdir(parents=True, exist_ok=True)
                path.write_text(text, encoding="utf-8")
    return changed
