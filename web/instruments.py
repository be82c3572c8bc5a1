"""The pictures of the *Instruments* panel, as small inline SVGs from a `Snapshot`.

- `lever_strip_svg`: the 150 mm slot flat, idle at the left, with its labelled zones (the
  regeneration zone of the power map, the power-available wall of the return force, each bump,
  the grain), the handle, the hand's intent and the force felt at the handle as an arrow;
- `attitude_svg`: an attitude indicator (horizon by pitch and roll, 10 deg a ladder rung)
  between an airspeed tape (TAS, knots) and an altitude tape (metres), with the climb rate;
- `map_svg`: the trail seen from above, north up, coloured by the power-flow case, the
  aircraft's position and heading, the runway at the origin.

Each is under ~2 kB and redrawn at a few hertz (`web/app.py`), so it adds little to a tab's
traffic.
"""

from __future__ import annotations

import math

from lever.mapping import PowerLeverMap
from web.scene import FLOW_CASE_RGB, ZONE_RGB, zones
from web.view import Snapshot

_W = 300


def _rgb(c: tuple[int, int, int]) -> str:
    return f"#{c[0]:02x}{c[1]:02x}{c[2]:02x}"


def lever_strip_svg(s: Snapshot, lever_map: PowerLeverMap) -> str:
    L = lever_map.stroke_m
    x0, x1 = 10.0, _W - 10.0

    def X(m: float) -> float:
        return round(x0 + (x1 - x0) * min(max(m / L, 0.0), 1.0), 1)

    lanes = {"regen": 18, "wall": 18, "bump": 30, "grain": 42}
    label = {"regen": "regen", "wall": "power available", "bump": "bump", "grain": "grain"}
    parts = [f'<rect x="{x0}" y="52" width="{x1 - x0}" height="8" fill="#3c4048" rx="3"/>']
    for mm in range(0, round(1e3 * L) + 1, 25):
        x = X(mm / 1e3)
        parts.append(f'<line x1="{x}" y1="60" x2="{x}" y2="64" stroke="#777"/>')
        parts.append(f'<text x="{x}" y="74" font-size="8" text-anchor="middle">{mm}</text>')
    labelled = set()
    for z in zones(s.scene, lever_map):
        if z.end_m <= z.start_m:
            continue
        y = lanes[z.kind]
        a, b = X(z.start_m), X(z.end_m)
        parts.append(
            f'<rect x="{a}" y="{y}" width="{max(b - a, 2.0)}" height="7" '
            f'fill="{_rgb(ZONE_RGB[z.kind])}" opacity="0.85"/>'
        )
        if z.kind not in labelled:
            labelled.add(z.kind)
            parts.append(f'<text x="{a + 1}" y="{y - 1}" font-size="8">{label[z.kind]}</text>')
    it = s.intent
    if it is not None:
        xi = X(it.position_m)
        parts.append(
            f'<path d="M{xi - 4},84 L{xi + 4},84 L{xi},78 Z" fill="#88c">'
            f"<title>intent {1e3 * it.position_m:.1f} mm</title></path>"
        )
    lv = s.lever
    if lv is not None:
        xh = X(lv.position_m)
        parts.append(f'<rect x="{xh - 3}" y="47" width="6" height="18" fill="#111" rx="2"/>')
        # the force felt, 2 px a newton, from the handle
        f = max(min(lv.force_meas_N, 60.0), -60.0)
        xf = round(xh + 2.0 * f, 1)
        if abs(f) >= 0.5:
            parts.append(
                f'<line x1="{xh}" y1="92" x2="{xf}" y2="92" stroke="#dc1ea0" stroke-width="3"/>'
                f'<path d="M{xf},88 L{xf + math.copysign(5, f)},92 L{xf},96 Z" fill="#dc1ea0"/>'
            )
        parts.append(
            f'<text x="{x1}" y="10" font-size="9" text-anchor="end" id="strip-force">'
            f"{1e3 * lv.position_m:.1f} mm, force {lv.force_meas_N:+.1f} N</text>"
        )
    return (
        f'<svg id="lever-strip" viewBox="0 0 {_W} 100" width="100%" '
        f'style="font-family:sans-serif">{"".join(parts)}</svg>'
    )


def attitude_svg(s: Snapshot) -> str:
    ac = s.aircraft
    if ac is None:
        return '<div id="attitude" style="color:#888">no aircraft state yet</div>'
    cx, cy, r = 150, 70, 62
    pitch = math.degrees(ac.pitch_rad)
    roll = math.degrees(ac.roll_rad)
    k = 2.5  # px a degree of pitch
    ladder = []
    for d in range(-30, 31, 10):
        if d == 0:
            continue
        y = round(cy - (d - pitch) * k, 1)
        w = 18 if d % 20 else 26
        ladder.append(
            f'<line x1="{cx - w}" y1="{y}" x2="{cx + w}" y2="{y}" stroke="#fff" stroke-width="1"/>'
            f'<text x="{cx + w + 3}" y="{y + 3}" font-size="8" fill="#fff">{d}</text>'
        )
    hy = round(cy + pitch * k, 1)
    horizon = (
        f'<g transform="rotate({-roll:.1f} {cx} {cy})">'
        f'<rect x="{cx - 3 * r}" y="{hy - 4 * r}" width="{6 * r}" height="{4 * r}" fill="#4a90d9"/>'
        f'<rect x="{cx - 3 * r}" y="{hy}" width="{6 * r}" height="{4 * r}" fill="#8b5a2b"/>'
        f'<line x1="{cx - 3 * r}" y1="{hy}" x2="{cx + 3 * r}" y2="{hy}" stroke="#fff" '
        f'stroke-width="1.5"/>{"".join(ladder)}</g>'
    )
    kt = ac.tas_m_s / 0.514444

    def tape(x: float, value: float, step: float, px: float, fmt: str, ident: str) -> str:
        marks = []
        base = math.floor(value / step) * step
        for i in range(-3, 5):
            v = base + i * step
            y = round(cy - (v - value) * px, 1)
            if 8 < y < 132:
                marks.append(
                    f'<text x="{x + 20}" y="{y + 3}" font-size="8" text-anchor="middle" '
                    f'fill="#ddd">{fmt.format(v)}</text>'
                )
        return (
            f'<rect x="{x}" y="8" width="40" height="124" fill="#222" rx="3"/>{"".join(marks)}'
            f'<rect x="{x}" y="{cy - 8}" width="40" height="16" fill="#000" stroke="#fff"/>'
            f'<text id="{ident}" x="{x + 20}" y="{cy + 4}" font-size="10" text-anchor="middle" '
            f'fill="#fff">{fmt.format(value)}</text>'
        )

    return (
        '<svg id="attitude" viewBox="0 0 300 150" width="100%" style="font-family:sans-serif">'
        f'<defs><clipPath id="adi"><circle cx="{cx}" cy="{cy}" r="{r}"/></clipPath></defs>'
        f'<g clip-path="url(#adi)">{horizon}</g>'
        f'<circle cx="{cx}" cy="{cy}" r="{r}" fill="none" stroke="#333" stroke-width="2"/>'
        f'<path d="M{cx - 30},{cy} L{cx - 10},{cy} L{cx},{cy + 6} L{cx + 10},{cy} '
        f'L{cx + 30},{cy}" fill="none" stroke="#fc0" stroke-width="3"/>'
        + tape(8, kt, 10, 2.0, "{:.0f}", "tape-speed")
        + tape(252, ac.up_m, 50, 0.4, "{:.0f}", "tape-alt")
        + '<text x="28" y="146" font-size="8" text-anchor="middle">TAS kt</text>'
        f'<text x="272" y="146" font-size="8" text-anchor="middle">alt m</text>'
        f'<text x="{cx}" y="146" font-size="9" text-anchor="middle" id="climb-ind">'
        f"climb {ac.climb_m_s:+.1f} m/s, roll {roll:+.0f}, pitch {pitch:+.1f} deg</text></svg>"
    )


def map_svg(s: Snapshot, max_points: int = 400) -> str:
    pts = list(s.trail)
    ac = s.aircraft
    if ac is not None:
        from web.view import TrailPoint

        pts.append(TrailPoint(ac.east_m, ac.north_m, ac.up_m, pts[-1].flow_case if pts else ""))
    if len(pts) < 2:
        return '<div id="map" style="color:#888">the trail appears once the aircraft moves</div>'
    step = max(1, math.ceil(len(pts) / max_points))
    pts = pts[::step] + ([pts[-1]] if (len(pts) - 1) % step else [])
    es = [p.east_m for p in pts] + [0.0]
    ns = [p.north_m for p in pts] + [0.0]
    e0, e1, n0, n1 = min(es), max(es), min(ns), max(ns)
    span = max(e1 - e0, n1 - n0, 500.0) * 1.1
    ec, nc = (e0 + e1) / 2, (n0 + n1) / 2
    W = H = 200

    def P(e: float, n: float) -> str:
        return f"{(e - ec) / span * W + W / 2:.1f},{H / 2 - (n - nc) / span * H:.1f}"

    lines = []
    run: list[str] = []
    case = pts[0].flow_case
    for p in pts:
        run.append(P(p.east_m, p.north_m))
        if p.flow_case != case:
            lines.append((case, run))
            run = [run[-1]]
            case = p.flow_case
    lines.append((case, run))
    polys = "".join(
        f'<polyline points="{" ".join(r)}" fill="none" stroke="{_rgb(FLOW_CASE_RGB.get(c, (150, 150, 150)))}" '
        'stroke-width="2.5"/>'
        for c, r in lines
        if len(r) >= 2
    )
    head = ""
    if ac is not None:
        x, y = (float(v) for v in P(ac.east_m, ac.north_m).split(","))
        hd = math.degrees(ac.heading_rad)
        head = (
            f'<path d="M{x},{y - 7} L{x + 4},{y + 5} L{x},{y + 2} L{x - 4},{y + 5} Z" '
            f'fill="#111" transform="rotate({hd:.0f} {x} {y})"/>'
        )
    rx, ry = (float(v) for v in P(0.0, 0.0).split(","))
    scale_m = 10 ** math.floor(math.log10(span / 2))
    sc_px = scale_m / span * W
    return (
        f'<svg id="map" viewBox="0 0 {W} {H + 14}" width="100%" style="font-family:sans-serif">'
        f'<rect width="{W}" height="{H}" fill="#eef2e8"/>'
        f'<circle cx="{rx}" cy="{ry}" r="3" fill="#555"/>{polys}{head}'
        f'<text x="4" y="12" font-size="9">N up</text>'
        f'<line x1="4" y1="{H + 8}" x2="{4 + sc_px:.1f}" y2="{H + 8}" stroke="#333" stroke-width="2"/>'
        f'<text x="{8 + sc_px:.1f}" y="{H + 11}" font-size="8">{scale_m:.0f} m</text></svg>'
    )
