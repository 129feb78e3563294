"""The ``abfcert import`` and ``abfcert export`` command groups (the ``onnx`` extra).

Registered lazily by :mod:`abfcert.cli.main`; importing this module without ``onnx``
installed raises ImportError, which the CLI turns into a one-line "needs an extra" error.
"""

from __future__ import annotations

from pathlib import Path

import click
import onnx  # noqa: F401  (the extra: fail at load time, not halfway through a command)
from rich.console import Console

from abfcert.errors import InputError

out = Console(highlight=False, soft_wrap=True)
err = Console(stderr=True, highlight=False)

TEMPLATE_HELP = """\b
The template is a candidate JSON document without network weights:
  controller  {"kind": "mlp", "inputs": [{"source": ...}, ...], "controls": [...]}
              (optional "output": {"squash": "tanh", "low": [...], "high": [...]} or
              {"squash": "none"}; no "layers"), or a complete analytic controller
  barrier     optional, {"inputs": [...]} over the domain dims (no "layers")
  everything else as in a candidate: system, domain, grid, unsafe, initial, hidden,
  signals, condition, loop, mode, samples, claims, provenance.
\b
The ONNX files fill in: every layer's weights, biases and activation (widened to float64
exactly); the input offset/scale from a Sub/Div (or Mul/Add) at the graph input; the
controller's tanh squash from a final Tanh + affine scaling. Template offsets/scales apply
only when the ONNX has no normalisation of its own. The controller file is the policy
before the actuator clip (a final Clip containing the actuator box is dropped).
Exit codes: 0 written, 2 bad input (one line, nothing written)."""


@click.group("import")
def import_group() -> None:
    """Import ONNX networks into candidates (the onnx extra)."""


@import_group.command("onnx", epilog=TEMPLATE_HELP)
@click.option("--barrier", type=click.Path(dir_okay=False), required=True, help="barrier ONNX")
@click.option(
    "--controller",
    type=click.Path(dir_okay=False),
    help="controller ONNX (omit for a template with an analytic controller)",
)
@click.option(
    "--template", type=click.Path(dir_okay=False), required=True, help="candidate template JSON"
)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True)
def import_onnx_command(barrier: str, controller: str | None, template: str, output: str) -> None:
    """Build a candidate from ONNX MLPs (Gemm/MatMul+Add, Relu, Tanh, Sigmoid, Softplus)."""
    from abfcert.attest import write_atomic
    from abfcert.exchange.onnx_import import import_onnx

    res = import_onnx(template, barrier, controller)
    write_atomic(Path(output), res.candidate)
    for note in res.notes:
        err.print(f"note: {note}")
    shapes = " → ".join(
        str(n) for n in [res.barrier.n_in, *(w.shape[0] for w, _, _ in res.barrier.layers)]
    )
    msg = f"candidate: {output} (barrier {shapes}"
    if res.controller is not None:
        c = res.controller
        msg += ", controller " + " → ".join(
            str(n) for n in [c.n_in, *(w.shape[0] for w, _, _ in c.layers)]
        )
        msg += ", tanh squash" if c.squash is not None else ""
    out.print(msg + "); check it with `abfcert check`")


@click.group("export")
def export_group() -> None:
    """Export to ONNX and VNN-LIB (the onnx extra)."""


@export_group.command("onnx")
@click.argument("candidate", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "directory", type=click.Path(file_okay=False), required=True)
def export_onnx_command(candidate: str, directory: str) -> None:
    """Write barrier.onnx, controller.onnx and template.json (the inverse of import onnx)."""
    from abfcert.attest import write_atomic
    from abfcert.exchange.mlp_export import export_networks
    from abfcert.schema import read_bytes

    files = export_networks(read_bytes(candidate, what="candidate"))
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {d}: {exc.strerror or exc}") from None
    for name, data in files.items():
        write_atomic(d / name, data)
    out.print(f"wrote {', '.join(files)} to {d}")


@export_group.command("vnnlib")
@click.argument("certificate", type=click.Path(dir_okay=False))
@click.option("--candidate", type=click.Path(dir_okay=False), required=True)
@click.option("-o", "--output", "directory", type=click.Path(file_okay=False), required=True)
@click.option(
    "--cells",
    "which",
    type=click.Choice(["undecided", "uncertified", "all"]),
    default="undecided",
    show_default=True,
    help="undecided; uncertified (undecided + proven violations); all boundary cells",
)
@click.option("--first", type=click.IntRange(1, None), help="only the first N selected cells")
@click.option(
    "--timeout",
    type=click.FloatRange(min=0, min_open=True),
    default=60.0,
    show_default=True,
    help="seconds per instance in instances.csv",
)
@click.option(
    "--zero-crossing/--no-zero-crossing",
    default=True,
    show_default=True,
    help="restrict to B(x) = 0 (the claim) or ask for the whole cell (the checker's proof)",
)
@click.option(
    "--saturation",
    type=click.Choice(["minmax", "relu"]),
    default="minmax",
    show_default=True,
    help="actuator saturation as Min/Max, or as ReLUs (better for CROWN-style verifiers)",
)
@click.option("--pubkey", type=click.Path(dir_okay=False), help="trusted public key (PEM)")
def export_vnnlib_command(
    certificate: str,
    candidate: str,
    directory: str,
    which: str,
    first: int | None,
    timeout: float,
    zero_crossing: bool,
    saturation: str,
    pubkey: str | None,
) -> None:
    """Write the certificate's open boundary cells as a VNN-COMP benchmark directory
    (instances.csv, onnx/lie.onnx, vnnlib/cell_*.vnnlib, manifest.json); a verifier's unsat
    answer on a cell certifies it."""
    from abfcert import attest
    from abfcert.exchange.selection import select_cells
    from abfcert.exchange.vnnlib_export import export_vnnlib
    from abfcert.schema import read_bytes

    cert = read_bytes(certificate, what="certificate")
    cand = read_bytes(candidate, what="candidate")
    key = attest.load_public_key(pubkey) if pubkey else None
    sel = select_cells(cert, cand, which, pubkey=key, first=first)  # type: ignore[arg-type]
    res = export_vnnlib(
        sel,
        cert,
        Path(directory),
        timeout=timeout,
        zero_crossing=zero_crossing,
        saturation=saturation,  # type: ignore[arg-type]
    )
    if sel.example_key:
        err.print("note: signed with the public EXAMPLE key (integrity, not authority)")
    for r in res.graph.rounded:
        err.print(f"note: the graph holds {r}, rounded to the nearest float64")
    shown = f"{res.cells:,}" + (f" of {sel.available:,}" if res.cells < sel.available else "")
    kind = {"all": "boundary", "uncertified": "uncertified"}.get(which, "undecided")
    out.print(
        f"wrote {shown} {kind} cells to {directory} (instances.csv, onnx/lie.onnx, "
        f"{res.cells} vnnlib files, manifest.json); inputs "
        + ", ".join(v.name for v in res.graph.variables)
    )
    if sel.available == 0:
        out.print(f"no {kind} cells: nothing is left for a verifier (try --cells all)")
