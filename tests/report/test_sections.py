"""Sections and figures appear exactly when their data do; big grids are downsampled, saying so."""

from __future__ import annotations

import numpy as np
import pytest

from abfcert.errors import InputError
from abfcert.report import MonitorView, render_report
from abfcert.schema import load_candidate
from tests.report import cases
from tests.report.htmltext import visible_text


def test_optional_sections_only_with_data(example, hostile, sampled, sphere):
    assert not {"trajectories", "monitor", "sampled"} & set(example.info.sections)
    assert 'id="trajectories"' not in example.html and 'id="monitor"' not in example.html
    assert "trajectories" in hostile.info.sections and "trajectories" in hostile.info.figures
    assert "sampled" in sampled.info.sections
    for r in (example, hostile, sampled, sphere):
        assert {
            "verdict",
            "numbers",
            "barrier",
            "regions",
            "separation",
            "crosscheck",
            "claim",
            "provenance",
        } <= set(r.info.sections)


def test_figures_by_dimension(example, example_bare, sphere):
    assert example.info.figures == ("barrier", "cells", "histogram")
    assert example_bare.info.figures == ("cells", "histogram")
    assert sphere.info.figures[:2] == ("scatter", "slices")


def test_leaking_regions_are_numbered_in_the_table(example, sphere):
    for r in (example, sphere):
        regions = r.statement["predicate"]["leaking_regions"]
        assert regions
        for reg in regions:
            assert (
                f'id="region-{reg["id"]}"' in r.html and f"<strong>R{reg['id']}</strong>" in r.html
            )


def test_trajectory_table(hostile):
    text = visible_text(hostile.html)
    assert "stanley" in text and "states with B < 0 (float evaluation)" in text


def test_monitor_section(out_dir, example):
    n = example.statement["predicate"]["grid"]["total"]
    flagged = np.zeros(n, dtype=bool)
    flagged[n // 2 : n // 2 + 40] = True
    info = render_report(
        example.statement,
        candidate=None,
        signature=None,
        out_path=out_dir / "monitor.html",
        monitor=MonitorView(
            horizon_steps=50, dt=0.01, flagged=flagged, description="within 50 steps"
        ),
    )
    assert "monitor" in info.sections and "monitor" in info.figures
    with pytest.raises(InputError, match="monitor has 3 cells"):
        render_report(
            example.statement,
            candidate=None,
            signature=None,
            out_path=out_dir / "m2.html",
            monitor=MonitorView(horizon_steps=5, flagged=np.zeros(3, dtype=bool)),
        )


def test_one_dimensional_domain(out_dir):
    statement, data = cases.check(cases.line_1d())
    info = render_report(
        statement, candidate=load_candidate(data), signature=None, out_path=out_dir / "line.html"
    )
    assert info.figures[0] == "line"


def test_big_2d_grid_is_downsampled_with_a_note(out_dir, example):
    st = cases.with_cells(
        example.statement, cases.sphere_codes(1000, 2), [-1.0, -1.0], [1.0, 1.0], ["x", "y"]
    )
    info = render_report(st, candidate=None, signature=None, out_path=out_dir / "big2d.html")
    assert any("downsampled 3×3" in n for n in info.notes)
    assert "downsampled 3×3" in visible_text(info.path.read_text())


def test_big_3d_scatter_is_thinned_with_a_note(out_dir, example):
    st = cases.with_cells(
        example.statement, cases.sphere_codes(120, 3), [-1.0] * 3, [1.0] * 3, ["x", "y", "z"]
    )
    info = render_report(st, candidate=None, signature=None, out_path=out_dir / "big3d.html")
    assert any(
        n.startswith("The scatter shows 14,912 of 29,824 certified cells (one in 2)")
        for n in info.notes
    ), info.notes
    assert not any("undecided cells" in n for n in info.notes)  # leaking cells are all drawn
    assert info.size_bytes < 10 * 1024 * 1024


def test_candidate_for_another_certificate_is_refused(out_dir, example, sphere):
    with pytest.raises(InputError, match="not the one this certificate covers"):
        render_report(
            example.statement,
            candidate=load_candidate(sphere.candidate),
            signature=None,
            out_path=out_dir / "mismatch.html",
        )
    with pytest.raises(InputError, match="sha256"):
        render_report(
            example.statement,
            candidate=load_candidate(example.candidate),
            signature=None,
            out_path=out_dir / "mismatch.html",
            candidate_sha256="0" * 64,
        )


def test_damaged_statement_is_one_line_input_error(out_dir, example):
    st = cases.copy(example.statement)
    st["predicate"]["decisions"]["data"] = "not base64!"
    with pytest.raises(InputError, match="decisions"):
        render_report(st, candidate=None, signature=None, out_path=out_dir / "damaged.html")
    st = cases.copy(example.statement)
    st["predicate"]["witnesses"][0]["p_plus"] = [0.0]
    with pytest.raises(InputError, match=r"witnesses\[0\]: points need 2 coordinates"):
        render_report(st, candidate=None, signature=None, out_path=out_dir / "damaged.html")
    st = cases.copy(example.statement)
    del st["predicate"]["verdict"]
    with pytest.raises(InputError, match="verdict"):
        render_report(st, candidate=None, signature=None, out_path=out_dir / "damaged.html")
    assert not (out_dir / "damaged.html").exists()


def test_counts_that_contradict_the_decisions_are_refused(out_dir, example):
    st = cases.copy(example.statement)
    st["predicate"]["counts"]["certified"] += 1
    with pytest.raises(InputError, match=r"counts .* differ from the decisions"):
        render_report(st, candidate=None, signature=None, out_path=out_dir / "counts.html")


def test_rendering_is_reproducible(out_dir, sphere):
    again = render_report(
        sphere.statement,
        candidate=load_candidate(sphere.candidate),
        signature=None,
        out_path=out_dir / "sphere-again.html",
    )
    assert again.path.read_bytes() == sphere.info.path.read_bytes()
