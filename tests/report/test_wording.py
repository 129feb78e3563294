"""The report never claims more than the certificate."""

from __future__ import annotations

import re

import pytest

from abfcert.errors import InputError
from abfcert.report import render_html
from tests.report import cases
from tests.report.htmltext import visible_text

PROOF_WORD = re.compile(r"(?<!not )(?<!no )\b(prove[dns]?|proofs?|provably)\b", re.I)


def evidence_word(html: str) -> str:
    m = re.search(r'<span class="evidence" data-evidence="([a-z]+)">([a-z]+)</span>', html)
    assert m and m.group(1) == m.group(2)
    return m.group(1)


def test_proved_headline_for_an_interval_certificate(example):
    assert evidence_word(example.html) == "proved" == example.info.evidence
    assert example.info.klass == "rejected"


def test_sampled_mode_says_estimated_never_proved(sampled):
    pred = sampled.statement["predicate"]
    assert pred["settings"]["mode"] == "sampled" and pred["verdict"]["evidence"] == "estimated"
    assert evidence_word(sampled.html) == "estimated"
    text = visible_text(sampled.html)
    assert "estimate" in text
    hits = [text[max(0, m.start() - 40) : m.end() + 20] for m in PROOF_WORD.finditer(text)]
    assert hits == [], hits
    assert "certified (estimated)" in text


def test_the_proof_word_check_can_fail(example):
    assert PROOF_WORD.search(visible_text(example.html))


def test_conditional_names_the_unproved_assumption(conditional):
    pred = conditional.statement["predicate"]
    assert pred["verdict"]["evidence"] == "conditional"
    assumption = pred["hidden"]["assumption"]
    assert assumption and "hidden states stay in H" in assumption
    assert evidence_word(conditional.html) == "conditional"
    banner = conditional.html.split('<section id="numbers">')[0]
    assert "Unproved assumption:" in banner and assumption in banner


def _render(statement):
    return render_html(statement, candidate=None, signature=None)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda p: p["settings"].update(mode="sampled"),
            "sampled-mode check with evidence 'proved'",
        ),
        (
            lambda p: p["verdict"].update(evidence="conditional"),
            "without naming the unproved assumption",
        ),
        (lambda p: p["verdict"].update(klass="almost-barrier"), "above ε_max"),
        (lambda p: p["verdict"].update(klass="barrier", epsilon=0.3), "class 'barrier' with ε"),
        (
            lambda p: (
                p["verdict"].update(klass="almost-barrier", epsilon=0.001),
                p["separation"].update(proved=False),
            ),
            "separation was not established",
        ),
        (
            lambda p: p["verdict"]["reasons"].append("assumed, not proved: the moon is cheese"),
            "not proved",
        ),
    ],
)
def test_over_claiming_certificates_are_refused(example, mutate, message):
    st = cases.copy(example.statement)
    mutate(st["predicate"])
    with pytest.raises(InputError, match=re.escape(message)):
        _render(st)


def test_proved_over_unproved_hidden_states_is_refused(conditional):
    st = cases.copy(conditional.statement)
    st["predicate"]["verdict"]["evidence"] = "proved"
    with pytest.raises(InputError, match="assumption that was not proved"):
        _render(st)


def test_epsilon_area_is_always_labelled_an_estimate(all_reports):
    for name, r in all_reports.items():
        text = visible_text(r.html)
        spots = [m.start() for m in re.finditer("ε_area", text)]
        assert len(spots) >= 2, name
        for at in spots:
            assert "estimat" in text[max(0, at - 60) : at + 60].lower(), (
                name,
                text[at - 60 : at + 60],
            )


def test_verdict_line_has_threshold_and_its_source(example):
    text = visible_text(example.html)
    # the one-line verdict (issue #19) names the threshold, then its source
    assert "exceeds ε_max = 0.01" in text and "(ε_max source: default)" in text
    assert "Requirement proved almost-barrier: not met" not in text  # the requirement is code
    assert "Requirement" in text and "not met" in text


def test_gamma_failures_with_a_passing_class_are_refused(example):
    st = cases.copy(example.statement)
    p = st["predicate"]
    p["condition"].update(kind="gamma", gamma=0.5, interior_cells=10, interior_failures=2)
    p["verdict"].update(klass="almost-barrier", epsilon=0.001)
    with pytest.raises(InputError, match="γ condition failed"):
        _render(st)
