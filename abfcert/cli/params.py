"""Click parameter types of the command line."""

from __future__ import annotations

import click

from abfcert.check.settings import CLASS_ORDER, EVIDENCE_ORDER


class Requirement(click.ParamType):
    """The weakest acceptable verdict, one argument: ``"proved almost-barrier"`` (or
    ``proved-almost-barrier``)."""

    name = "VERDICT"

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[str, str]:
        if isinstance(value, tuple):
            return value  # type: ignore[return-value]
        text = " ".join(str(value).split())
        evidence, sep, klass = text.replace(" ", "-", 1).partition("-")
        if not sep or evidence not in EVIDENCE_ORDER or klass not in CLASS_ORDER:
            self.fail(
                f"{value!r} is not a verdict: give EVIDENCE CLASS in one argument, evidence "
                f"one of {', '.join(EVIDENCE_ORDER)}, class one of {', '.join(CLASS_ORDER)} "
                "(e.g. --require 'proved almost-barrier')",
                param,
                ctx,
            )
        return evidence, klass
