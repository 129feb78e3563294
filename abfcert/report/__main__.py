"""``python -m abfcert.report``: render one report, or regenerate the shipped ones.

    python -m abfcert.report render CERT [--candidate CAND] -o REPORT.html
    python -m abfcert.report regenerate [certificates]

Certificates signed by a key other than the shipped example key need ``--key PUB.pem``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from abfcert.attest import load_public_key
from abfcert.errors import AbfcertError
from abfcert.report.files import regenerate, report_from_files


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m abfcert.report", description="HTML safety reports")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render one certificate")
    r.add_argument("certificate", type=Path)
    r.add_argument("-o", "--output", type=Path, required=True)
    r.add_argument("--candidate", type=Path)
    r.add_argument("--key", type=Path, action="append", help="trusted public key (PEM); repeatable")
    g = sub.add_parser("regenerate", help="rewrite the report of every certificate under a folder")
    g.add_argument("root", type=Path, nargs="?", default=Path("certificates"))
    g.add_argument("--key", type=Path, action="append")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        keys = [load_public_key(k) for k in args.key] if args.key else None
        if args.command == "render":
            infos = [
                report_from_files(
                    args.certificate, args.output, candidate=args.candidate, trusted_keys=keys
                )
            ]
        else:
            infos = regenerate(args.root, keys)
            if not infos:
                print(f"no certificates under {args.root}")
    except AbfcertError as exc:
        print(f"error: {exc.one_line()}", file=sys.stderr)
        return exc.exit_code
    for i in infos:
        print(
            f"{i.path}: {i.evidence} {i.klass}, {i.size_bytes / 1e6:.2f} MB, "
            f"figures {', '.join(i.figures)}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
