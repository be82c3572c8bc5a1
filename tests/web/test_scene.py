"""Scene geometry: attitude against the direction-cosine formulas, closed outward meshes, lever zones."""

import math
import re
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import web
from cosim.contracts.messages import Bump, Graininess, HapticScene, ReturnForce
from lever.mapping import PowerLeverMap
from web import scene
from web.app import SKY_RGB

angles = st.floats(-math.pi, math.pi, allow_nan=False)


def _R_from_quat(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@given(angles, st.floats(-1.4, 1.4), angles)
def test_nose_and_wing_directions_match_aviation_formulas(roll, pitch, heading):
    """Nose (body x) in ENU: (sin psi cos theta, cos psi cos theta, sin theta); the right wing
    (-y body) dips by sin(roll) cos(pitch): the textbook direction cosines."""
    R = _R_from_quat(scene.attitude_wxyz(roll, pitch, heading))
    nose = R @ [1, 0, 0]
    ref = [
        math.sin(heading) * math.cos(pitch),
        math.cos(heading) * math.cos(pitch),
        math.sin(pitch),
    ]
    assert np.allclose(nose, ref, atol=1e-9)
    right_wing = R @ [0, -1, 0]
    assert math.isclose(right_wing[2], -math.sin(roll) * math.cos(pitch), abs_tol=1e-9)
    assert np.allclose(R, scene.R_world_body(roll, pitch, heading), atol=1e-9)


def test_level_flight_north_points_nose_north():
    R = scene.R_world_body(0.0, 0.0, 0.0)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(R @ [0, 0, 1], [0, 0, 1])


def _edges_shared_twice(faces):
    from collections import Counter

    c = Counter()
    for a, b, d in faces:
        for e in ((a, b), (b, d), (d, a)):
            c[tuple(sorted(e))] += 1
    return set(c.values()) == {2}


def test_box_volume_is_exact():
    v, f = scene.box((1.0, 2.0, 3.0), (2.0, 3.0, 4.0))
    assert math.isclose(scene.signed_volume_m3(v, f), 24.0, rel_tol=1e-12)


def test_aircraft_parts_are_closed_and_point_outwards():
    parts = scene.aircraft_meshes()
    assert {"fuselage", "wing", "htail", "fin", "prop"} <= set(parts)
    for name, m in parts.items():
        assert m.faces.max() < len(m.vertices), name
        assert scene.signed_volume_m3(m.vertices, m.faces) > 0, name
        if name != "gear" and name != "prop":  # merged parts are several closed shells
            assert _edges_shared_twice(m.faces.tolist()), name


def test_aircraft_has_panthera_proportions():
    """Span 10.86 m and length ~8 m (public Panthera data), wing across y, nose at +x."""
    m = scene.aircraft_meshes()
    span = np.ptp(m["wing"].vertices[:, 1])
    length = np.ptp(m["fuselage"].vertices[:, 0])
    assert math.isclose(span, 10.86, rel_tol=1e-3)
    assert 7.5 < length < 8.5
    assert m["fin"].vertices[:, 2].max() > m["fuselage"].vertices[:, 2].max()


def test_runway_quad_has_the_runway_area_and_heading():
    rw = scene.LJMB_RUNWAY
    v, f = scene.runway_mesh(rw)
    area = sum(0.5 * np.linalg.norm(np.cross(v[b] - v[a], v[c] - v[a])) for a, b, c in f)
    assert math.isclose(area, rw.length_m * rw.width_m, rel_tol=1e-5)
    along = v[1] - v[0]
    assert math.isclose(
        math.atan2(along[0], along[1]) % (2 * math.pi), rw.heading_rad, abs_tol=1e-6
    )


def test_zones_follow_the_haptic_scene():
    lm = PowerLeverMap()
    sc = HapticScene(
        bumps=(Bump(center_m=0.05, width_m=0.004),),
        return_force=ReturnForce(force_N=40.0, onset_m=0.12),
        graininess=Graininess(start_m=0.0, end_m=0.15),
    )
    zs = {z.kind: z for z in scene.zones(sc, lm)}
    assert zs["regen"].start_m == 0.0 and zs["regen"].end_m == lm.regen_end_m
    assert math.isclose(zs["bump"].start_m, 0.046) and math.isclose(zs["bump"].end_m, 0.054)
    assert zs["wall"].start_m == 0.12 and zs["wall"].end_m == lm.stroke_m
    assert [z.kind for z in scene.zones(None, lm)] == ["regen"]
    pts, cols = scene.zone_segments(list(zs.values()))
    assert pts.shape == (4, 2, 3) and cols.shape == (4, 2, 3)


def test_force_arrow_points_along_the_force():
    a = scene.force_arrow(0.05, -20.0)
    assert math.isclose(a[0, 1, 0] - a[0, 0, 0], -20.0 * scene.ARROW_M_PER_N, rel_tol=1e-6)
    assert (a[1:, 1, 0] > a[0, 1, 0]).all()  # the head's strokes point back from the tip


def test_runway_is_read_from_the_airfield_data():
    """The view draws LJMB's runway from aircraft/airfields.py: centred between the thresholds."""
    from aircraft.airfields import LJMB

    rw = scene.runway_from_airfield(LJMB)
    t32, t14 = LJMB.runways["32"], LJMB.runways["14"]
    assert math.isclose(
        rw.center_east_m, (t32.threshold_east_m + t14.threshold_east_m) / 2, abs_tol=1.0
    )
    assert math.isclose(
        rw.center_north_m, (t32.threshold_north_m + t14.threshold_north_m) / 2, abs_tol=1.0
    )
    assert rw.length_m == t32.length_m and rw.width_m == t32.width_m
    assert math.isclose(rw.heading_rad, math.radians(t32.heading_true_deg))


def test_light_mode_sky_is_the_apps_sky():
    """The light 3D mode hides viser's background quad and draws the sky as the canvas's CSS
    gradient (web/view3d.js): its colours must be the app's background image's (SKY_RGB)."""
    js = (Path(web.__file__).parent / "view3d.js").read_text()
    m = re.search(r"const SKY = \[\[(\d+), (\d+), (\d+)\], \[(\d+), (\d+), (\d+)\]\];", js)
    assert m is not None, "view3d.js: no SKY constant"
    got = tuple(int(x) for x in m.groups())
    assert (got[:3], got[3:]) == SKY_RGB
