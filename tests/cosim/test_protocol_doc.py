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


def test_the_minimal_device_has_the_projects_scene_bounds():
    from cosim.contracts import scene_bounds as sb

    mld = minimal_device()
    for name in (
        "FORCE_RANGE_N",
        "VISCOUS_RANGE_N_S_M",
        "SPRING_RANGE_N_M",
        "STUCK_BAND_RANGE_M_S",
        "WIDTH_RANGE_M",
        "POSITION_RANGE_M",
    ):
        assert getattr(mld, name) == getattr(sb, name), name
    assert mld.MAX_BUMPS <= sb.MAX_BUMPS_BOUND


def test_the_documents_bounds_table_is_scene_bounds():
    from cosim.contracts import scene_bounds as sb

    rows = dict(re.findall(r"^\| `([\w.\[\]]+)` \| [^|]+ \| ([^|]+) \|", DOC, flags=re.M))

    def rng(name: str) -> tuple[float, float]:
        m = re.match(r"(?:above )?(-?[\d.e+-]+) to (-?[\d.e+-]+)", rows[name].strip())
        assert m, rows[name]
        return float(m.group(1)), float(m.group(2))

    for name in ("friction.coulomb_N", "friction.stiction_N", "bumps[].max_N"):
        assert rng(name) == sb.FORCE_RANGE_N, name
    for name in ("graininess.max_N", "return_force.force_N"):
        assert rng(name) == sb.FORCE_RANGE_N, name
    assert rng("friction.viscous_N_s_m") == sb.VISCOUS_RANGE_N_S_M
    assert rng("friction.spring_N_m") == sb.SPRING_RANGE_N_M
    assert rows["friction.spring_N_m"].startswith("above 0")
    assert rng("friction.stuck_band_m_s") == sb.STUCK_BAND_RANGE_M_S
    assert rng("bumps[].width_m") == rng("graininess.width_m") == sb.WIDTH_RANGE_M
    for name in ("bumps[].center_m", "return_force.onset_m"):
        assert rng(name) == sb.POSITION_RANGE_M, name
    assert f"at most {sb.MAX_BUMPS_BOUND}" in rows["bumps"]


OUT_OF_BOUNDS = [
    b'{"schema":1,"graininess":{"max_N":5.0,"width_m":1e-320,"start_m":0.0,"end_m":0.15}}',
    b'{"schema":1,"bumps":[{"center_m":0.0,"width_m":0.1,"max_N":1.7e308}]}',
    b'{"schema":1,"bumps":[{"center_m":0.0,"width_m":0.00005,"max_N":5.0}]}',
    b'{"schema":1,"return_force":{"force_N":-1.0,"onset_m":0.0}}',
    b'{"schema":1,"return_force":{"force_N":1.0,"onset_m":11.0}}',
    b'{"schema":1,"friction":{"coulomb_N":1.0,"stiction_N":1.0,"viscous_N_s_m":0.0,'
    b'"stuck_band_m_s":0.005,"spring_N_m":0.0}}',
    b'{"schema":1.0,"return_force":{"force_N":1.0,"onset_m":0.0}}',
]


@pytest.mark.parametrize("payload", OUT_OF_BOUNDS)
def test_the_minimal_device_rejects_what_the_bounds_reject(payload):
    from cosim.contracts.scene_bounds import bound_problems

    mld = minimal_device()
    with pytest.raises(ValueError):
        mld.parse_scene(payload)
    try:
        scene = messages.decode(HapticScene, payload)
    except messages.DecodeError:
        return  # the decoder already rejects it (schema 1.0 is not an integer literal)
    assert bound_problems(scene)


def test_the_recipe_is_one_command_and_starts_no_second_scene_sender():
    readme = (ROOT / "README.md").read_text()
    for text in (readme, DOC):
        assert "cosim run --lever external" in text
        assert "--device external --connect" not in text  # the old recipe's second sender
    assert "transport/link/tx/lease" in DOC and "Z_TRANSPORT_LEASE 500" in DOC
    assert "The fade overrides the ramps" in DOC
