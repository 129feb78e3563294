"""The ``abfcert`` command line.

Exit codes: ``check`` 0 when the verdict meets ``--require``, 1 when it does not; ``verify`` 0
when every check passes, 1 when any fails (it says which); ``show``/``report`` 1 when the
signature does not verify; 2 for bad input everywhere (malformed, hostile or ill-posed files or
arguments, unwritable outputs, usage errors); 3 only for an internal error (a bug). Errors are
one line, never a traceback.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread per process (measured 15–50× faster here)

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import click  # noqa: E402
from rich.console import Console  # noqa: E402

from abfcert.cli.params import Requirement  # noqa: E402
from abfcert.cli.paths import output_path  # noqa: E402
from abfcert.errors import EXIT_BAD_INPUT, AbfcertError, InputError  # noqa: E402

EXIT_HELP = """\b
Exit codes:
  0  the verdict meets --require (check) / every check passed (verify)
  1  the verdict does not meet --require / a check failed (it says which)
  2  bad input: malformed, hostile or ill-posed files or arguments
  3  internal error (a bug in abfcert; ABFCERT_DEBUG=1 shows the traceback)"""

err = Console(stderr=True, highlight=False)
out = Console(highlight=False, soft_wrap=True)


_LAZY = {
    "evaluate": (
        "abfcert.learn.evaluate_cli",
        "evaluate",
        "Compare controllers in closed loop against a barrier (the learn extra)",
    ),
    "export": ("abfcert.exchange.cli", "export_group", "ONNX and VNN-LIB export (the onnx extra)"),
    "import": ("abfcert.exchange.cli", "import_group", "Import ONNX networks (the onnx extra)"),
    "monitor": ("abfcert.monitor.cli", "monitor", "Runtime safety monitor: build, run a trace"),
    "torcs": ("abfcert.torcs.cli", "torcs", "TORCS simulator setup and tools (the torcs extra)"),
    "train": (
        "abfcert.learn.cli",
        "train",
        "Train policies and barrier candidates (the learn extra)",
    ),
}


class _Group(click.Group):
    """Handles errors (one line, documented exit codes) and loads optional extras lazily."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted([*super().list_commands(ctx), *_LAZY])

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in _LAZY and name not in self.commands:
            module, attr, help_text = _LAZY[name]
            try:
                import importlib

                return getattr(importlib.import_module(module), attr)  # type: ignore[no-any-return]
            except ImportError as exc:
                msg = f"`abfcert {name}` needs an extra: {exc}"

                @click.command(
                    name=name, help=help_text, context_settings={"ignore_unknown_options": True}
                )
                @click.argument("args", nargs=-1, type=click.UNPROCESSED)
                def missing(args: tuple[str, ...]) -> None:
                    raise InputError(msg)

                return missing
        return super().get_command(ctx, name)

    def main(self, *args: object, standalone_mode: bool = True, **kwargs: object) -> object:  # type: ignore[override]
        """Click's standalone mode, except that usage errors are one line (exit 2)."""
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)  # type: ignore[call-overload]
        try:
            rv = super().main(*args, standalone_mode=False, **kwargs)  # type: ignore[call-overload]
        except click.UsageError as exc:
            where = exc.ctx.command_path if exc.ctx is not None else "abfcert"
            msg = " ".join(exc.format_message().split())
            click.echo(f"error: {msg} (see `{where} --help`)", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except click.ClickException as exc:
            click.echo(f"error: {' '.join(exc.format_message().split())}", err=True)
            sys.exit(exc.exit_code)
        except click.exceptions.Abort:
            click.echo("aborted", err=True)
            sys.exit(130)
        sys.exit(rv if isinstance(rv, int) else 0)

    def invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except AbfcertError as exc:
            click.echo(f"error: {exc.one_line()}", err=True)  # one line, never wrapped
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:
            err.print("interrupted")
            sys.exit(130)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException, SystemExit):
            raise
        except Exception as exc:
            if os.environ.get("ABFCERT_DEBUG"):
                raise
            msg = " ".join(f"{type(exc).__name__}: {exc}".split())
            click.echo(f"internal error: {msg} (set ABFCERT_DEBUG=1 for details)", err=True)
            sys.exit(3)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]}, epilog=EXIT_HELP)
@click.version_option(package_name="abfcert")
def cli() -> None:
    """Learn and certify neural almost-barrier functions for path-tracking controllers."""


def _check_outputs(
    candidate: str,
    output: str | None,
    transitions: str | None,
    key: str | None,
    report_path: str | None,
    emit_queries: str | None,
) -> Path:
    """Every file `check` will write, validated before any work; the certificate's path."""
    inputs = [candidate, transitions, key]
    out_path = output_path(
        output or Path(candidate).with_suffix(".certificate.json"),
        what="certificate",
        option="--output",
        inputs=inputs,
    )
    if report_path:
        output_path(report_path, what="report", option="--report", inputs=inputs, others=[out_path])
    if emit_queries:
        output_path(emit_queries, what="queries", option="--emit-queries", inputs=[candidate])
    return out_path


def _load_private_key(key: str | None) -> tuple[object, str]:
    from abfcert import attest

    if key:
        return attest.load_private_key(key), f"key {key}"
    own = attest.default_key_dir() / "abfcert-ed25519.key"
    if own.is_file():
        return attest.load_private_key(own), f"your key {own}"
    return attest.load_private_key(
        attest.example_private_key_path()
    ), "the public EXAMPLE key (integrity only, not authority)"


@cli.command(epilog=EXIT_HELP)
@click.argument("candidate", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="certificate path [default: <candidate>.certificate.json]",
)
@click.option(
    "--key",
    type=click.Path(dir_okay=False),
    help="Ed25519 private key (PEM) [default: yours from `abfcert keygen`, else the example key]",
)
@click.option(
    "--depth",
    type=click.IntRange(0, 60),
    default=None,
    help="deepest refinement level; refinement is adaptive (each open cell until decided or "
    "its leaf budget is spent), so this is a backstop [default: 30]",
)
@click.option(
    "--max-leaves-per-cell",
    type=click.IntRange(1, 1 << 24),
    default=None,
    help="leaf budget of one cell (refinement; enclosure and separation too unless "
    "--side-leaves-per-cell) [default: 4096]",
)
@click.option(
    "--side-leaves-per-cell",
    type=click.IntRange(1, 1 << 24),
    default=None,
    help="leaf budget of one cell in the enclosure and separation proofs (few cells, value "
    "bounds only) [default: --max-leaves-per-cell]",
)
@click.option(
    "--max-leaves",
    type=click.IntRange(0, 1 << 40),
    default=None,
    help="leaf budget of the whole grid, shared over the open cells; 0: none [default: 16M]",
)
@click.option(
    "--split",
    type=click.Choice(["all", "cyclic"]),
    default="all",
    show_default=True,
    help="refinement: each leaf into its 2^d children a level, or in two along one dimension "
    "at a time, in turn (the budget spent in finer steps: more cells certified, more time)",
)
@click.option(
    "--lie-bound",
    type=click.Choice(["interval", "affine"]),
    default="interval",
    show_default=True,
    help="the Lie-derivative bound: the interval dot product, or that intersected with its "
    "affine-arithmetic form over the leaf (tighter on small leaves; about twice the check time)",
)
@click.option(
    "--monotone-controls",
    is_flag=True,
    help="with --lie-bound affine: where L_f B provably rises (falls) with a control over the "
    "leaf, its lower bound also at CROWN's lower (upper) linear bound of that control, which "
    "has no relaxation gap",
)
@click.option(
    "--split-disturbances",
    is_flag=True,
    help="the refinement splits the disturbances' box too, as one more axis (for a policy that "
    "reads a disturbance, whose relaxation over W never shrinks with the leaf)",
)
@click.option(
    "--workers",
    type=click.IntRange(1, 256),
    default=None,
    help="worker processes of the local pool [default: all cores]",
)
@click.option(
    "--scheduler",
    metavar="tcp://HOST:PORT",
    default=None,
    help="run the cells on the Dask cluster of this scheduler (the dask extra; not with --workers)",
)
@click.option(
    "--dask-local",
    type=click.IntRange(1, 256),
    metavar="N",
    default=None,
    help="run the cells on a local Dask cluster of N single-threaded worker processes "
    "(the dask extra; not with --workers)",
)
@click.option(
    "--epsilon-max",
    type=click.FloatRange(0, 1),
    default=None,
    help="largest ε for almost-barrier [default: 0.01]",
)
@click.option(
    "--require",
    type=Requirement(),
    default=None,
    help="weakest acceptable verdict, one argument, e.g. 'conditional almost-barrier' "
    "[default: 'proved almost-barrier']",
)
@click.option(
    "--mode",
    type=click.Choice(["interval", "sampled"]),
    default=None,
    help="interval (sound) or sampled (the paper's estimate) [default: the candidate's mode.kind]",
)
@click.option(
    "--tau",
    type=click.FloatRange(0, None),
    default=None,
    help="certification margin τ ≥ 0 [default: 1e-9]",
)
@click.option(
    "--chunk-size",
    type=click.IntRange(0, 10_000_000),
    default=0,
    help="cells per chunk (results never depend on it) [default: automatic]",
)
@click.option(
    "--transitions",
    type=click.Path(dir_okay=False),
    help="sampled mode: transitions answering --emit-queries",
)
@click.option(
    "--emit-queries",
    type=click.Path(dir_okay=False),
    help="sampled mode: write the states needing transitions, then stop",
)
@click.option(
    "--report",
    "report_path",
    type=click.Path(dir_okay=False),
    help="also write the HTML safety report",
)
@click.option("--quiet", is_flag=True, help="no progress bar")
def check(
    candidate: str,
    output: str | None,
    key: str | None,
    depth: int | None,
    max_leaves_per_cell: int | None,
    side_leaves_per_cell: int | None,
    max_leaves: int | None,
    split: str,
    lie_bound: str,
    monotone_controls: bool,
    split_disturbances: bool,
    workers: int | None,
    scheduler: str | None,
    dask_local: int | None,
    epsilon_max: float | None,
    require: tuple[str, str] | None,
    mode: str | None,
    tau: float | None,
    chunk_size: int,
    transitions: str | None,
    emit_queries: str | None,
    report_path: str | None,
    quiet: bool,
) -> None:
    """Certify CANDIDATE and write a signed certificate."""
    from abfcert.api import build_settings, check_bytes, sign_and_write
    from abfcert.cli import engine as engines
    from abfcert.cli.summary import print_summary
    from abfcert.schema import read_bytes

    if monotone_controls and lie_bound != "affine":
        raise click.UsageError("--monotone-controls needs --lie-bound affine")
    engines.validate(
        scheduler=scheduler,
        dask_local=dask_local,
        workers=workers,
        sampled=mode == "sampled" or emit_queries is not None,
    )
    out_path = _check_outputs(candidate, output, transitions, key, report_path, emit_queries)
    data = read_bytes(candidate, what="candidate")
    if mode is None:  # the mode the candidate declares (an external controller: sampled)
        from abfcert.schema import load_candidate

        mode = load_candidate(data).mode.kind
        engines.validate(
            scheduler=scheduler, dask_local=dask_local, workers=workers, sampled=mode == "sampled"
        )
    settings = build_settings(
        depth=depth,
        max_leaves_per_cell=max_leaves_per_cell,
        max_leaves_total=max_leaves,
        split=split,
        lie_bound=lie_bound,
        split_disturbances=split_disturbances,
        side_leaves_per_cell=side_leaves_per_cell or 0,
        monotone_controls=monotone_controls,
        workers=workers,
        epsilon_max=epsilon_max,
        require=require,
        mode=mode,
        tau=tau,
        chunk_size=chunk_size,
    )
    if emit_queries:
        from abfcert.check.sampled import emit_queries as emit

        n = emit(data, Path(emit_queries))
        err.print(
            f"wrote {n:,} queries to {emit_queries}; answer them with a driver, then run check --transitions"
        )
        return
    private_key, key_desc = _load_private_key(key)
    with engines.opened(scheduler, dask_local) as engine:
        result = check_bytes(
            data,
            settings,
            transitions=Path(transitions) if transitions else None,
            show_progress=not quiet,
            console=err,
            engine=engine,
        )
        ran_on = engine.describe() if engine is not None else None
    envelope = sign_and_write(result.statement, private_key, out_path)
    if report_path:
        from abfcert.api import write_report

        public = private_key.public_key()  # type: ignore[attr-defined]
        write_report(envelope, data, Path(report_path), trusted_keys=[public])
    print_summary(
        result.predicate,
        out,
        signature=f"certificate: {out_path} (signed with {key_desc})"
        + (f"; report: {report_path}" if report_path else ""),
        engine=ran_on,
    )
    sys.exit(0 if result.predicate.verdict.meets_requirement else 1)


@cli.command(epilog=EXIT_HELP)
@click.argument("certificate", type=click.Path(dir_okay=False))
@click.option(
    "--candidate",
    type=click.Path(dir_okay=False),
    help="the candidate file, to check its hash (needed for --recheck)",
)
@click.option(
    "--pubkey",
    type=click.Path(dir_okay=False),
    help="trusted public key (PEM) [default: the example key]",
)
@click.option(
    "--recheck",
    is_flag=True,
    help="re-run the check and compare decisions, ε, witnesses and zero points",
)
@click.option(
    "--recheck-sample",
    type=click.IntRange(1, 10_000_000),
    default=None,
    metavar="N",
    help="re-run N boundary cells drawn at random (seeded) instead of the whole check",
)
@click.option(
    "--sample-seed",
    type=click.IntRange(0),
    default=0,
    show_default=True,
    help="for --recheck-sample",
)
@click.option("--workers", type=click.IntRange(1, 256), default=1, show_default=True)
@click.option(
    "--transitions",
    type=click.Path(dir_okay=False),
    help="sampled mode: the transitions the certificate was estimated from (for --recheck)",
)
def verify(
    certificate: str,
    candidate: str | None,
    pubkey: str | None,
    recheck: bool,
    recheck_sample: int | None,
    sample_seed: int,
    workers: int,
    transitions: str | None,
) -> None:
    """Audit a certificate: signature, schema, candidate hash, arithmetic [, re-check]."""
    from abfcert import attest
    from abfcert.check.verify import verify_certificate
    from abfcert.progress import progress_bar
    from abfcert.schema import read_bytes

    env = read_bytes(certificate, what="certificate")
    cand = read_bytes(candidate, what="candidate") if candidate else None
    key = attest.load_public_key(pubkey) if pubkey else None
    if (recheck or recheck_sample) and cand is None:
        flag = "--recheck" if recheck else "--recheck-sample"
        raise InputError(f"{flag} needs --candidate")
    trans = read_bytes(transitions, what="transitions") if transitions else None
    with progress_bar(err if recheck else None, "re-checking cells") as cb:
        rep = verify_certificate(
            env,
            candidate=cand,
            pubkey=key,
            do_recheck=recheck,
            workers=workers,
            transitions=trans,
            progress=cb.cells,
            recheck_sample=recheck_sample or 0,
            sample_seed=sample_seed,
        )
    for f in rep.findings:
        mark = "[green]ok[/green]  " if f.passed else "[red]FAIL[/red]"
        out.print(f"{mark} {f.name}: {f.detail}")
    if rep.example_key:
        out.print(
            "[yellow]note:[/yellow] signed with the deliberately public EXAMPLE key: this proves integrity, not authority"
        )
    elif rep.keyid and not rep.key_trusted:
        out.print("[yellow]note:[/yellow] the signing key is not trusted")
    if rep.ok:
        out.print("[bold green]valid[/bold green]")
        sys.exit(0)
    failed = ", ".join(f.name for f in rep.findings if not f.passed)
    out.print(f"[bold red]invalid[/bold red]: failed {failed}")
    sys.exit(1)


@cli.command()
@click.argument("certificate", type=click.Path(dir_okay=False))
@click.option("--pubkey", type=click.Path(dir_okay=False), help="trusted public key (PEM)")
def show(certificate: str, pubkey: str | None) -> None:
    """Print a human summary of a certificate (after checking its signature)."""
    from abfcert import attest
    from abfcert.check.verify import open_certificate
    from abfcert.cli.summary import print_summary
    from abfcert.schema import read_bytes

    env = read_bytes(certificate, what="certificate")
    key = attest.load_public_key(pubkey) if pubkey else None
    v, pred = open_certificate(env, [key] if key else None)
    sig = f"signature valid, key {v.keyid[:16]}…" + (
        " (the public EXAMPLE key: integrity, not authority)" if v.is_example_key else ""
    )
    print_summary(
        pred, out, signature=sig, timing_label=f"the check took (issued {pred.issued_at})"
    )


@cli.command()
@click.option(
    "--out",
    "directory",
    type=click.Path(file_okay=False),
    default=None,
    help="directory [default: your config dir]",
)
@click.option("--name", default="abfcert-ed25519", show_default=True)
@click.option("--force", is_flag=True, help="overwrite an existing key pair")
def keygen(directory: str | None, name: str, force: bool) -> None:
    """Create an Ed25519 key pair for signing certificates (private key mode 0600)."""
    from abfcert import attest

    d = Path(directory) if directory else attest.default_key_dir()
    priv, pub = d / f"{name}.key", d / f"{name}.pub"
    kid = attest.generate_keypair(priv, pub, overwrite=force)
    out.print(f"private key {priv} (mode 0600)\npublic key  {pub}\nkey id      {kid}")


@cli.command()
@click.argument("certificate", type=click.Path(dir_okay=False))
@click.option(
    "--candidate", type=click.Path(dir_okay=False), help="the candidate (for barrier plots)"
)
@click.option("--pubkey", type=click.Path(dir_okay=False), help="trusted public key (PEM)")
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True)
@click.option(
    "--monitor", type=click.Path(dir_okay=False), help="add the monitor section (its monitor file)"
)
@click.option(
    "--evaluation",
    type=click.Path(dir_okay=False),
    help="add the controller comparison from `abfcert evaluate`'s JSON (simulation, not proof; "
    "it must be of the certified candidate)",
)
def report(
    certificate: str,
    candidate: str | None,
    pubkey: str | None,
    output: str,
    monitor: str | None,
    evaluation: str | None,
) -> None:
    """Render the self-contained HTML safety report of a certificate.

    A certificate whose signing key is not known (no --pubkey for it) is still rendered, with
    the banner saying first that nothing in it is authenticated; the exit code is then 1, as
    `show` and `verify` fail it. An evaluation file of another candidate than the certified
    one is refused (exit 2, no report written)."""
    from abfcert import attest
    from abfcert.api import write_report
    from abfcert.schema import read_bytes

    path = output_path(
        output, what="report", option="--output", inputs=[certificate, candidate, evaluation]
    )
    env = read_bytes(certificate, what="certificate")
    cand = read_bytes(candidate, what="candidate") if candidate else None
    keys: list[object] | None = [attest.load_public_key(pubkey)] if pubkey else None
    view = None
    if monitor:
        from abfcert.monitor.view import monitor_view

        view = monitor_view(read_bytes(monitor, what="monitor"), env, keys)  # type: ignore[arg-type]
    ev_view = None
    if evaluation:
        from abfcert.report.evaluation import read_evaluation

        ev_view = read_evaluation(evaluation)
    with err.status("rendering the report (figures)"):
        info = write_report(env, cand, path, trusted_keys=keys, monitor=view, evaluation=ev_view)
    out.print(f"report: {output}")
    if not info.signature_verified:
        out.print(
            "[bold red]signature NOT VERIFIED[/bold red]: the signing key is unknown "
            "(give it with --pubkey); the report says so in its banner"
        )
        sys.exit(1)


def _external_driver(candidate: Path) -> tuple[object, str | None]:
    """The actions of the candidate's controller when it is external and abfcert can run it
    (``mpc``); ``(None, None)`` for a controller the equations driver evaluates itself."""
    from abfcert.schema import load_candidate, read_bytes

    cand = load_candidate(read_bytes(str(candidate), what="candidate"))
    if cand.controller.kind != "external":
        return None, None
    if cand.controller.name != "mpc":
        raise InputError(
            f"the external controller {cand.controller.name!r} has no abfcert driver (known: "
            "mpc): answer the queries with the driver that runs it (schemas/transitions)",
            field="candidate.controller",
        )
    import importlib

    try:  # by name, as the learn extra's commands are: nothing on the checker side imports it
        mpc_control = importlib.import_module("abfcert.learn.mpc_driver").mpc_control
    except ImportError:
        raise InputError(
            "driving the external mpc controller needs the learn extra (pip install 'abfcert[learn]')",
            field="candidate.controller",
        ) from None
    return mpc_control(cand)  # type: ignore[no-any-return]


@cli.command(epilog=EXIT_HELP)
@click.argument("queries", type=click.Path(dir_okay=False))
@click.option("--candidate", type=click.Path(dir_okay=False), required=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True)
@click.option("--substeps", type=click.IntRange(1, 10_000), default=10, show_default=True)
def drive(queries: str, candidate: str, output: str, substeps: int) -> None:
    """Answer sampled-mode QUERIES by simulating the candidate's equations (built-in driver).

    A candidate whose controller is the external ``mpc`` is driven by abfcert's MPC (the learn
    extra), rebuilt from the configuration the candidate records."""
    from abfcert.drivers.equations import answer_file

    output_path(output, what="transitions", option="--output", inputs=[queries, candidate])
    control, source = _external_driver(Path(candidate))
    n = answer_file(
        Path(candidate), Path(queries), Path(output), substeps=substeps, control=control,
        source=source,
    )  # fmt: skip
    out.print(f"wrote {n:,} transitions to {output}")


@cli.group()
def schema() -> None:
    """The JSON Schema files of the file formats."""


@schema.command("generate")
@click.option("--check", "check_only", is_flag=True, help="fail when the committed files differ")
@click.option("--dir", "directory", type=click.Path(file_okay=False), default=None)
def schema_generate(check_only: bool, directory: str | None) -> None:
    """Write schemas/*.schema.json from the pydantic models."""
    from abfcert.schema.generate import write_schemas

    changed = write_schemas(Path(directory) if directory else None, check_only=check_only)
    if check_only and changed:
        raise InputError(
            f"schema files are out of date: {', '.join(changed)} (run `abfcert schema generate`)"
        )
    out.print("schemas up to date" if not changed else f"wrote {', '.join(changed)}")


def main() -> None:
    try:
        cli.main(standalone_mode=True)
    except SystemExit:
        raise
    except Exception as exc:  # pragma: no cover - the group handles everything
        if os.environ.get("ABFCERT_DEBUG"):
            raise
        err.print(f"internal error: {exc}")
        sys.exit(3)


__all__ = ["EXIT_BAD_INPUT", "cli", "main"]
