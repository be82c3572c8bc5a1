"""Trial rows on disk: one JSON file a trial (written atomically), `results.csv`."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim.experiments.definition import METRICS


def atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _json_default(o: Any) -> Any:
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return str(o)


def encode_row(row: Mapping[str, Any]) -> str:
    clean = {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()
    }
    return json.dumps(clean, default=_json_default, sort_keys=False)


def decode_row(text: str) -> dict[str, Any]:
    row = json.loads(text)
    for k, v in row.items():
        if v is None and (k in METRICS or k.startswith(("rt_", "notice_"))):
            row[k] = math.nan
    return row


def write_results(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """One row per trial, CSV (pandas.read_csv reads it); NaN written as empty. Nested values
    (a trial's episodes, its TLX answers) are left out: they have files of their own."""
    cols: list[str] = []
    for r in rows:
        for k, v in r.items():
            if k not in cols and not isinstance(v, (list, dict)):
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(
            {k: ("" if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()}
        )
    atomic_write(path, buf.getvalue())
