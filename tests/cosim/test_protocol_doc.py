"""docs/lever-protocol.md says what the code does: its JSON examples decode as the types they name,
its byte dump is what the encoder writes, its fault table is lever/faults.py, and the
minimal example device's validation agrees with the project's decoder on bad scenes.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

from cosim.contracts import messages
from cosim.contracts.messages import DeviceInfo, HapticScene, LeverIntent, LeverState
from lever import faults

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "lever-protocol.md").read_text()
TYPES = {
    "HapticScene": HapticScene,
    "LeverState": LeverState,
    "LeverIntent": LeverIntent,
    "DeviceInfo": DeviceInfo,
}


def examples() -> list[tuple[str, str]]:
    return re.findall(r"<!-- (\w+) -->\n```json\n(.*?)\n```", DOC, flags=re.S)


def minimal_device():
    path = ROOT / "docs" / "examples" / "minimal_lever_device.py"
    spec = importlib.util.spec_from_file_location("minimal_lever_device_doc", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_every_type_has_an_example():
    assert {name for name, _ in examples()} == set(TYPES)


@pytest.mark.parametrize(("name", "text"), examples())
def test_json_examples_decode_and_reencode_byte_for_byte(name, text):
    msg = messages.decode(TYPES[name], text.encode())
    assert messages.encode(msg).decode() == text


def test_byte_dump_is_the_encoders_output():
    dump = re.search(r"```\n(0000 .*?)\n```", DOC, flags=re.S)
    assert dump is not None
    raw = bytes.fromhex("".join(line[6:53] for line in dump.group(1).splitlines()))
    msg = LeverIntent(seq=7, t_s=0.07, position_m=0.075, source="web")
    assert raw == messages.encode(msg)
    assert f"({len(raw)} bytes)" in DOC


def test_fault_table_is_lever_faults():
    rows = re.findall(r"^\| (\d+) \| (0x[0-9a-f]+) \| `(\w+)` \|", DOC, flags=re.M)
    assert {int(v, 16): n for _, v, n in rows} == faults.NAMES
    assert all(int(v, 16) == 1 << int(b) for b, v, _ in rows)


@pytest.mark.parametrize(
    "payload",
    [
        b"{not json",
        b'{"schema":2,"seq":0,"t_s":0.0}',
        b'{"schema":1,"seq":0,"t_s":0.0,"bumps":[{"center_m":"x","width_m":0.01,"max_N":5}]}',
        b'{"schema":1,"seq":0,"t_s":0.0,"return_force":{"force_N":NaN,"onset_m":0}}',
        b'{"schema":1,"seq":0,"t_s":0.0,"return_force":{"force_N":1e999,"onset_m":0}}',
        b"[1, 2]",
    ],
)
def test_minimal_device_rejects_what_the_decoder_rejects(payload):
    mld = minimal_device()
    with pytest.raises(messages.DecodeError):
        messages.decode(HapticScene, payload)
    with pytest.raises(ValueError):
        mld.parse_scene(payload)


def test_minimal_device_patterns_match_the_simulated_device():
    # The example's pattern laws are the reference device's (lever/patterns.py), same signs.
    from lever import patterns

    mld = minimal_device()
    for x in (0.060, 0.071, 0.075, 0.079, 0.090):
        scene = mld.parse_scene(
            b'{"schema":1,"bumps":[{"center_m":0.075,"width_m":0.004,"max_N":10.0}]}'
        )
        assert mld.pattern_force_N(scene, x, 0.0) == pytest.approx(
            patterns.bump_force_N(x, 0.075, 0.004, 10.0), abs=1e-9
        )
    g = b'{"schema":1,"graininess":{"max_N":10.0,"width_m":0.004,"start_m":0.0,"end_m":0.15}}'
    scene = mld.parse_scene(g)
    for x in (0.001, 0.003, 0.0105, 0.1479, 0.1495):
        assert mld.pattern_force_N(scene, x, 0.0) == pytest.approx(
            patterns.graininess_force_N(x, 10.0, 0.004, 0.0, 0.15), abs=1e-9
        )
    r = mld.parse_scene(b'{"schema":1,"return_force":{"force_N":6.0,"onset_m":0.05}}')
    assert mld.pattern_force_N(r, 0.10, 0.0) == patterns.return_force_N(0.10, 6.0, 0.05, 0.0)
    assert mld.pattern_force_N(r, 0.01, 0.0) == 0.0
