"""The kinematic row's candidate for the loop as it is deployed: the same policy and barrier,
the policy acting every 0.01 s with its action held in between (the environment's RK4 step), and
its network running in float32 (torch). Writes certificates/kinematic/deployed.candidate.json;
then `abfcert check` certifies that loop (see README.md)."""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def deployed(candidate: dict[str, object], dt: float = 0.01) -> dict[str, object]:
    c = json.loads(json.dumps(candidate))
    c["name"] = f"{c['name']}-deployed"
    c["description"] = (
        f"{c.get('description', '')} Deployed loop: sample-and-hold every {dt:g} s, the policy "
        "network executed in float32."
    ).strip()
    c["loop"] = {"kind": "zero_order_hold", "dt": dt}
    c["controller"]["precision"] = "float32"
    return c


if __name__ == "__main__":
    src = json.loads((HERE / "candidate.json").read_text())
    out = HERE / "deployed.candidate.json"
    out.write_text(json.dumps(deployed(src), allow_nan=False, separators=(",", ":")) + "\n")
    print(f"wrote {out}")
