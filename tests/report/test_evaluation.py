"""The controller-comparison section (``report --evaluation``): drawn from the file only, refused
for another candidate, old files without drawing data still render, hostile files are one-line
input errors."""

from __future__ import annotations

import json

import pytest

from abfcert.errors import InputError
from abfcert.report import evaluation_view, render_report
from abfcert.report.evaluation import MAX_EVALUATION_BYTES
from abfcert.schema import load_candidate
from abfcert.schema.common import Limits
from tests.report.cases import HOSTILE
from tests.report.evaluations import hand_evaluation, old_format, to_bytes
from tests.report.htmltext import visible_text

FIGURES = ("evaluation-escapes", "evaluation-trajectories", "evaluation-tracking")


def _doc(example):
    return hand_evaluation(example.candidate, ["x", "y"])


def _render(example, out_dir, name, doc, *, candidate=True):
    cand = load_candidate(example.candidate) if candidate else None
    sha = example.statement["predicate"]["candidate"]["sha256"]
    return render_report(
        example.statement,
        candidate=cand,
        signature=None,
        out_path=out_dir / name,
        candidate_sha256=sha if candidate else None,
        evaluation=evaluation_view(to_bytes(doc)),
    )


def test_the_section_shows_table_figures_and_says_simulation(example, out_dir):
    info = _render(example, out_dir, "ev.html", _doc(example))
    assert "evaluation" in info.sections
    assert info.sections.index("evaluation") < info.sections.index("provenance")
    assert set(FIGURES) <= set(info.figures)
    html = info.path.read_text()
    for key in FIGURES:
        assert f'id="fig-{key}"' in html
    text = visible_text(html)
    assert "Controller comparison (simulation)" in text
    assert "Simulation, not proof" in text and "not covered by the certificate" not in text
    assert "nothing here is covered by the certificate's claim" in text
    # stanley, worst κ: 7/50 with its Wilson interval; the mpc row; tracking and solve columns
    assert "7/50 = 14 % [6.95 %, 26.2 %]" in text
    assert "mpc" in text and "0.12 / 0.5 m" in text and "0.04 / 0.06 ms" in text
    assert "worst-case κ (greedy adversary)" in text and "random κ" in text
    assert "records no sample trajectories" not in text


def test_the_section_is_absent_without_the_option(example):
    assert "evaluation" not in example.info.sections
    assert 'id="evaluation"' not in example.html


def test_old_file_without_drawing_data_renders_table_and_bars(example, out_dir):
    doc = old_format(_doc(example))
    assert "samples" not in json.dumps(doc)
    info = _render(example, out_dir, "old.html", doc)
    assert "evaluation-escapes" in info.figures
    assert "evaluation-trajectories" not in info.figures
    assert "evaluation-tracking" not in info.figures
    text = visible_text(info.path.read_text())
    assert "records no sample trajectories" in text and "records no tracking traces" in text
    assert "7/50 = 14 %" in text


def test_without_the_candidate_trajectories_are_drawn_over_the_cells(example, out_dir):
    info = _render(example, out_dir, "nocand.html", _doc(example), candidate=False)
    assert "evaluation-trajectories" in info.figures
    assert "give --candidate for B's zero level" in visible_text(info.path.read_text())


def test_an_evaluation_of_another_candidate_is_refused(example, out_dir):
    doc = _doc(example)
    doc["candidate_sha256"] = "0" * 64
    with pytest.raises(InputError, match="the evaluation is of another candidate") as e:
        _render(example, out_dir, "other.html", doc)
    assert "\n" not in e.value.one_line()
    assert not (out_dir / "other.html").exists()


def test_other_barrier_dimensions_are_refused(example, out_dir):
    doc = _doc(example)
    doc["barrier_dims"] = ["y", "x"]
    with pytest.raises(InputError, match="barrier dimensions"):
        _render(example, out_dir, "dims.html", doc)
    assert not (out_dir / "dims.html").exists()


def test_hostile_names_are_escaped(example, out_dir):
    doc = _doc(example)
    doc["controllers"][0]["name"] = f"neural {HOSTILE} $\\frac{{1}}{{0}}$"
    doc["controllers"][0]["description"] = HOSTILE
    info = _render(example, out_dir, "hostile-ev.html", doc)
    html = info.path.read_text()
    assert HOSTILE not in html and "&lt;script&gt;" in html


def _set(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return doc


def _hostile():
    def base():
        return hand_evaluation(b'{"name": "c"}', ["x", "y"])

    sample = base()["controllers"][0]["samples"][0]
    trace = base()["controllers"][0]["trace"]
    yield "not JSON", b"{nope", "evaluation is not valid JSON"
    yield "a list", b"[]", "evaluation"
    yield "duplicate key", b'{"a": 1, "a": 2}', "duplicate key"
    yield (
        "another schema version",
        to_bytes(_set(base(), ["schema_version"], "abfcert/evaluation/v9")),
        "evaluation.schema_version",
    )
    yield (
        "a candidate file",
        json.dumps({"schema_version": "abfcert/candidate/v1"}).encode(),
        "unsupported schema_version",
    )
    yield (
        "NaN share",
        to_bytes(base()).replace(b'"share": 0.0', b'"share": NaN', 1),
        "evaluation.controllers[0].scenarios[0].escaped.share",
    )
    yield (
        "Infinity in a trajectory",
        to_bytes(_set(base(), ["controllers", 0, "samples", 0, "points", 0, 0], 1.0)).replace(
            b"1.0", b"Infinity", 1
        ),
        "Infinity is not allowed",
    )
    yield (
        "too many sample trajectories",
        to_bytes(
            _set(
                base(),
                ["controllers", 0, "samples"],
                [sample] * (Limits.MAX_EVALUATION_SAMPLES + 1),
            )
        ),
        "evaluation.controllers[0].samples",
    )
    yield (
        "too many points",
        to_bytes(
            _set(
                base(),
                ["controllers", 1, "samples", 0, "points"],
                [[0.0, 0.0]] * (Limits.MAX_EVALUATION_POINTS + 1),
            )
        ),
        "evaluation.controllers[1].samples[0].points",
    )
    yield (
        "too long a trace",
        to_bytes(
            _set(
                base(),
                ["controllers", 0, "trace"],
                {k: [0.0] * (Limits.MAX_TRACE_POINTS + 1) for k in trace},
            )
        ),
        "evaluation.controllers[0].trace",
    )
    yield (
        "misaligned trace",
        to_bytes(_set(base(), ["controllers", 0, "trace", "dv"], [0.0])),
        "one entry per time",
    )
    yield (
        "points of the wrong width",
        to_bytes(_set(base(), ["controllers", 2, "samples", 1, "points"], [[0.0, 0.0, 0.0]])),
        "one per barrier dimension",
    )
    yield (
        "ragged points",
        to_bytes(_set(base(), ["controllers", 2, "samples", 1, "points"], [[0.0, 0.0], [1.0]])),
        "points[1] has 1 coordinates",
    )
    yield (
        "reference of the wrong length",
        to_bytes(_set(base(), ["reference"], [0.0])),
        "reference needs one value per state",
    )
    yield (
        "unknown field",
        to_bytes(_set(base(), ["controllers", 0, "extra"], 1)),
        "evaluation.controllers[0].extra",
    )
    yield (
        "a share above 1",
        to_bytes(_set(base(), ["controllers", 0, "scenarios", 0, "unsafe", "share"], 2.0)),
        "evaluation.controllers[0].scenarios[0].unsafe.share",
    )
    yield (
        "too big a file",
        b" " * (MAX_EVALUATION_BYTES + 1),
        "limit",
    )


HOSTILE_FILES = list(_hostile())


@pytest.mark.parametrize(
    ("data", "needle"), [(d, n) for _, d, n in HOSTILE_FILES], ids=[c for c, _, _ in HOSTILE_FILES]
)
def test_hostile_files_are_one_line_input_errors(data, needle):
    with pytest.raises(InputError) as e:
        evaluation_view(data)
    line = e.value.one_line()
    assert needle in line and "\n" not in line, line


def test_a_valid_hand_built_file_is_valid():
    view = evaluation_view(to_bytes(hand_evaluation(b'{"name": "c"}', ["x", "y"])))
    assert view.has_samples and view.has_traces
    old = evaluation_view(to_bytes(old_format(hand_evaluation(b'{"name": "c"}', ["x", "y"]))))
    assert not old.has_samples and not old.has_traces
