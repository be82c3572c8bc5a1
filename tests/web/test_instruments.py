"""The instrument pictures: the horizon moves by pitch and turns by roll, the tapes read the
airspeed in knots and the altitude, the lever strip puts the handle and the zones where they
are along the slot, the map colours the trail by flow case."""

import math
import re

from cosim.contracts.messages import Bump, HapticScene, LeverIntent, ReturnForce
from lever.mapping import PowerLeverMap
from tests.web.test_view import ac, lv, pt
from web import instruments
from web.scene import FLOW_CASE_RGB
from web.view import View


def test_attitude_indicator_and_tapes():
    v = View()
    a = ac(1.0, 0.0)
    import msgspec

    a = msgspec.structs.replace(a, pitch_rad=math.radians(8.0), roll_rad=math.radians(-20.0))
    v.feed("host/aircraft", a)
    svg = instruments.attitude_svg(v.snapshot())
    assert "rotate(20.0 150 70)" in svg  # the horizon turns against the roll
    # the horizon line 2.5 px a degree below the centre for a nose-up pitch
    assert f'y1="{70 + 8.0 * 2.5}"' in svg
    assert re.search(r'id="tape-speed"[^>]*>97<', svg)  # 50 m/s = 97.2 kt
    assert re.search(r'id="tape-alt"[^>]*>100<', svg)


def test_lever_strip_places_handle_zones_and_force():
    m = PowerLeverMap()
    v = View()
    v.feed(
        "lever/scene",
        HapticScene(
            bumps=(Bump(center_m=0.075),), return_force=ReturnForce(force_N=5, onset_m=0.12)
        ),
    )
    v.feed("lever/intent", LeverIntent(position_m=0.06, source="web"))
    v.feed("lever/state", lv(1.0, 0.075))
    svg = instruments.lever_strip_svg(v.snapshot(), m)
    x = lambda mm: round(10 + 280 * mm / (1e3 * m.stroke_m), 1)  # noqa: E731
    assert f'<rect x="{x(75) - 3}" y="47"' in svg  # the handle at 75 mm
    assert f'<rect x="{x(120)}" y="18"' in svg and "power available" in svg  # the wall
    assert "bump" in svg and "regen" in svg
    assert "force +3.0 N" in svg


def test_map_colours_the_trail_by_flow_case():
    v = View(trail_step_m=10.0)
    v.feed("host/powertrain", pt(0.0, "a"))
    for i in range(50):
        v.feed("host/aircraft", ac(i * 1.0, 20.0 * i))
    v.feed("host/powertrain", pt(50.0, "d"))
    for i in range(50, 80):
        v.feed("host/aircraft", ac(i * 1.0, 20.0 * i))
    svg = instruments.map_svg(v.snapshot())
    col = lambda c: "#{:02x}{:02x}{:02x}".format(*FLOW_CASE_RGB[c])  # noqa: E731
    assert svg.count("<polyline") == 2 and col("a") in svg and col("d") in svg
