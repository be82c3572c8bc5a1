"""`cosim export LOG --csv DIR`: one CSV file per message type of a recording.

Columns: `key`, `t_s` (the recording's time), then the message's fields; nested structures
are flattened with dots (`friction.coulomb_N`), tuples of structures by index
(`bumps.0.center_m`), tuples of strings joined with `|` (`cues`).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Any

from cosim.contracts.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export a recording (MCAP) to CSV, one file per message type",
        description="Write one CSV per message type of an MCAP recording made by `cosim run`.",
    )
    p.add_argument("log", metavar="LOG", help="the MCAP recording")
    p.add_argument("--csv", required=True, metavar="DIR", help="directory for the CSV files")
    p.set_defaults(func=run)


def flatten(obj: Any, prefix: str = "", out: dict[str, Any] | None = None) -> dict[str, Any]:
    """A decoded message (dict from JSON) as flat columns."""
    out = {} if out is None else out
    if isinstance(obj, dict):
        for k, v in obj.items():
            flatten(v, f"{prefix}{k}.", out)
    elif isinstance(obj, list):
        if all(not isinstance(x, dict | list) for x in obj):
            out[prefix[:-1]] = "|".join(str(x) for x in obj)
        else:
            for i, v in enumerate(obj):
                flatten(v, f"{prefix}{i}.", out)
    else:
        out[prefix[:-1]] = obj
    return out


def export_csv(log: str | Path, out_dir: str | Path) -> dict[str, int]:
    """Write the CSVs; returns rows written per file name."""
    from cosim.host.recording import read_recording

    log = Path(log)
    if not log.is_file():
        raise UserError(f"recording {log}: no such file")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--csv {out}: cannot create: {exc}") from None
    # group rows by message type (the key's last two parts name it: host/powertrain, ...)
    rows: dict[str, list[dict[str, Any]]] = {}
    for key, t_s, msg in read_recording(log, decode=False):
        name = "_".join(key.split("/")[-2:])
        row = {"key": key, "t_s": t_s}
        flatten(msg, "", row)
        rows.setdefault(name, []).append(row)
    written: dict[str, int] = {}
    for name, items in rows.items():
        cols: dict[str, None] = {}
        for r in items:
            for c in r:
                cols.setdefault(c, None)
        path = out / f"{name}.csv"
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=list(cols), restval="")
            w.writeheader()
            w.writerows(items)
        written[path.name] = len(items)
    return written


def run(args: argparse.Namespace) -> int:
    written = export_csv(args.log, args.csv)
    if not written:
        print(f"cosim export: {args.log} holds no messages", file=sys.stderr)
        return 1
    for name, n in sorted(written.items()):
        print(f"{Path(args.csv) / name}: {n} rows")
    return 0
