"""The shipped Foxglove layout: what web/foxglove.py makes, and every path names a real topic
of a real recording and a field its messages carry."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.host.recording import read_recording
from web.foxglove import layout

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_layout_is_the_generated_one():
    shipped = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    assert shipped == layout("default")


@pytest.mark.process  # makes a recording with a `cosim run` child process
def test_every_path_names_a_topic_and_a_field_of_a_recording(tmp_path):
    rec = tmp_path / "r.mcap"
    r = subprocess.run(
        [sys.executable, "-m", "cosim", "run", "short", "--mode", "in-process",
         "--record", str(rec), "--max-time", "3", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    fields: dict[str, set[str]] = {}
    for key, _, msg in read_recording(rec, decode=False):
        fields.setdefault(key, set()).update(msg)
    lay = layout("default")
    paths = [p["value"] for c in lay["configById"].values() for p in c.get("paths", ())]
    paths.append(lay["configById"]["RawMessages!events"]["topicPath"] + ".kind")
    assert len(paths) >= 11
    for p in paths:
        m = re.fullmatch(r'"([^"]+)"\.(\w+)', p)
        assert m, p
        topic, field = m.groups()
        assert topic in fields, (topic, sorted(fields))
        assert field in fields[topic], (p, sorted(fields[topic]))

    # every panel in the tree is configured, and every configured panel is in the tree
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(lay["layout"])) == sorted(lay["configById"])
