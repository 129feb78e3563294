"""The exchange tests need the onnx extra; onnxruntime (the dev extra) is their reference."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # builders
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "check"))  # cases
