"""The side panels as HTML, pure functions of a `Snapshot` (no viser here, so they are testable).

Every figure a test or a user looks for carries an `id` (`sim-time`, `flow-case`, `soc`,
`powerd`, `powera`, `failures`, `cues`, `bus-health`, ...). The power-flow diagram is an inline
SVG: the three sources and sinks of the paper's Figure 1 around the DC bus, each branch drawn
in the direction its power flows, with the power on it, and the active Figure 2 case.
"""

from __future__ import annotations

import html
import math

from cosim.contracts.keys import OBSERVER
from cosim.contracts.messages import FLOW_CASE_TEXT
from web.scene import FLOW_CASE_RGB
from web.view import PEERS, Snapshot

_FONT = "font-family:ui-monospace,Menlo,Consolas,monospace;font-size:12px;line-height:1.45"


def _kw(power_W: float) -> str:
    return f"{power_W / 1e3:+.1f} kW" if abs(power_W) >= 50 else "0.0 kW"


def _rgb(c: tuple[int, int, int]) -> str:
    return f"rgb({c[0]},{c[1]},{c[2]})"


def _row(label: str, value: str, ident: str = "") -> str:
    idattr = f' id="{ident}"' if ident else ""
    return (
        f'<div style="display:flex;justify-content:space-between"><span>{label}</span>'
        f"<b{idattr}>{value}</b></div>"
    )


def status_html(s: Snapshot) -> str:
    ac = s.aircraft
    rows = [_row("sim time", f"{s.t_s:.1f} s", "sim-time")]
    if ac is not None:
        rows += [
            _row("phase", html.escape(ac.phase), "phase"),
            _row("altitude", f"{ac.up_m:.0f} m", "altitude"),
            _row("position E/N", f"{ac.east_m:.0f} / {ac.north_m:.0f} m", "position"),
            _row("airspeed (TAS)", f"{ac.tas_m_s:.1f} m/s", "tas"),
            _row("heading", f"{math.degrees(ac.heading_rad) % 360:.0f} deg", "heading"),
            _row("climb", f"{ac.climb_m_s:+.1f} m/s", "climb"),
        ]
    else:
        rows.append('<div id="phase">waiting for the host...</div>')
    return f'<div style="{_FONT}">{"".join(rows)}</div>'


def _arrow(x1: float, y1: float, x2: float, y2: float, power_W: float, color: str) -> str:
    """A branch from (x1, y1) to (x2, y2), reversed when power_W < 0, width by |power|."""
    if abs(power_W) < 50:
        return (
            f'<line x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}" stroke="#bbb" stroke-width="2" '
            'stroke-dasharray="4 3"/>'
        )
    if power_W < 0:
        x1, y1, x2, y2 = x2, y2, x1, y1
    w = 2 + min(abs(power_W) / 25e3, 6)
    return (
        f'<line x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}" stroke="{color}" stroke-width="{w:.1f}" '
        'marker-end="url(#ah)"/>'
    )


def power_flow_html(s: Snapshot) -> str:
    """The serial-hybrid power flows: ICE+generator and battery to the DC bus, bus to motor."""
    pt = s.powertrain
    if pt is None:
        return f'<div style="{_FONT}" id="flow-case">no powertrain state yet</div>'
    case = pt.flow_case
    col = _rgb(FLOW_CASE_RGB.get(case, FLOW_CASE_RGB[""]))
    failed = set(pt.failures)
    ice_col = "#c33" if {"ice", "generator"} & failed else col
    bat_col = "#c33" if "battery_string" in failed else col

    def box(x: int, y: int, w: int, label: str, sub: str, ident: str, bad: bool = False) -> str:
        fill = "#fde2e2" if bad else "#f4f6fa"
        return (
            f'<rect x="{x}" y="{y}" width="{w}" height="38" rx="5" fill="{fill}" stroke="#667"/>'
            f'<text x="{x + w / 2}" y="{y + 15}" text-anchor="middle" font-size="11" '
            f'font-weight="bold">{label}</text>'
            f'<text x="{x + w / 2}" y="{y + 30}" text-anchor="middle" font-size="11" '
            f'id="{ident}">{sub}</text>'
        )

    svg = (
        '<svg viewBox="0 0 300 150" width="100%" xmlns="http://www.w3.org/2000/svg">'
        '<defs><marker id="ah" viewBox="0 0 10 10" refX="8" refY="5" markerWidth="4" '
        'markerHeight="4" orient="auto-start-reverse"><path d="M0,0 L10,5 L0,10 z" '
        'fill="context-stroke"/></marker></defs>'
        + box(
            4,
            8,
            92,
            "ICE + GEN",
            _kw(pt.generator_power_W),
            "p-ice",
            bool({"ice", "generator"} & failed),
        )
        + box(4, 100, 92, "BATTERY", _kw(pt.battery_power_W), "p-bat", "battery_string" in failed)
        + '<rect x="128" y="20" width="14" height="110" rx="3" fill="#556"/>'
        '<text x="135" y="145" text-anchor="middle" font-size="10">DC bus</text>'
        + box(196, 54, 100, "MOTOR + PROP", _kw(pt.power_shaft_W), "p-motor")
        + _arrow(96, 27, 128, 45, pt.generator_power_W, ice_col)
        + _arrow(96, 119, 128, 105, pt.battery_power_W, bat_col)
        + _arrow(142, 73, 196, 73, pt.motor_power_W, col)
        + "</svg>"
    )
    caption = FLOW_CASE_TEXT.get(case, case)
    head = (
        f'<div><span id="flow-case" style="display:inline-block;min-width:1.6em;text-align:center;'
        f'background:{col};color:white;border-radius:4px;font-weight:bold">'
        f"{html.escape(case or '-')}</span> {html.escape(caption)}</div>"
    )
    return f'<div style="{_FONT}">{head}{svg}</div>'


def energy_html(s: Snapshot) -> str:
    """SoC with bat_stat, fuel, powerd against powera."""
    pt = s.powertrain
    if pt is None:
        return f'<div style="{_FONT}">-</div>'
    stat_col = {"normal": "#2a8", "low": "#e90", "empty": "#c33"}.get(pt.bat_stat, "#888")
    soc_pct = 100.0 * pt.soc_norm
    bar = (
        '<div style="background:#ddd;height:8px;border-radius:4px">'
        f'<div style="width:{max(0.0, min(100.0, soc_pct)):.1f}%;height:8px;border-radius:4px;'
        f'background:{stat_col}"></div></div>'
    )
    over = pt.powerd_W > pt.powera_W + 1.0
    pd_style = "color:#c33" if over else ""
    flags = []
    if pt.charging:
        flags.append("charging")
    if pt.regenerating:
        flags.append("regenerating")
    rows = [
        _row("SoC", f"{soc_pct:.1f} %", "soc"),
        bar,
        _row("battery", f'<span style="color:{stat_col}">{pt.bat_stat}</span>', "bat-stat"),
        _row("fuel", f"{pt.fuel_kg:.2f} kg", "fuel"),
        _row(
            "power demanded",
            f'<span style="{pd_style}">{pt.powerd_W / 1e3:.1f} kW</span>',
            "powerd",
        ),
        _row("power available", f"{pt.powera_W / 1e3:.1f} kW", "powera"),
        _row("shaft power", f"{pt.power_shaft_W / 1e3:.1f} kW", "pshaft"),
        _row("battery temp", f"{pt.battery_temp_K - 273.15:.1f} C", "bat-temp"),
        _row("mode", ", ".join(flags) or "-", "pt-mode"),
    ]
    return f'<div style="{_FONT}">{"".join(rows)}</div>'


def cues_html(s: Snapshot) -> str:
    """Active cues (the rules that built the haptic scene), the lever, failures."""
    cues = s.scene.cues if s.scene is not None else ()
    failures = s.powertrain.failures if s.powertrain is not None else ()
    chips = "".join(
        f'<span style="background:#e7ecf7;border-radius:3px;padding:0 4px;margin:1px;'
        f'display:inline-block">{html.escape(c)}</span>'
        for c in cues
    )
    fails = ", ".join(html.escape(f) for f in failures) or "none"
    fail_style = "color:#c33;font-weight:bold" if failures else ""
    rows = [
        f'<div>cues: <span id="cues">{chips or "none"}</span></div>',
        f'<div>failures: <span id="failures" style="{fail_style}">{fails}</span></div>',
    ]
    lv = s.lever
    if lv is not None:
        rows += [
            _row("lever", f"{1e3 * lv.position_m:.1f} mm", "lever-pos"),
            _row("force felt", f"{lv.force_meas_N:+.1f} N", "force-meas"),
            _row("force reference", f"{lv.force_ref_N:+.1f} N", "force-ref"),
        ]
        if lv.faults:
            rows.append(_row("device faults", f"0x{lv.faults:x}", "faults"))
    if s.intent is not None:
        rows.append(
            _row(
                "intent",
                f"{1e3 * s.intent.position_m:.1f} mm ({html.escape(s.intent.source)})",
                "intent",
            )
        )
        why = lever_why(s)
        if why:
            rows.append(f'<div id="lever-why" style="color:#b50">{html.escape(why)}</div>')
    return f'<div style="{_FONT}">{"".join(rows)}</div>'


LEVER_GAP_M = 0.002
"""The lever and the intent further apart than this (and the lever not moving) = not following."""


def lever_why(s: Snapshot) -> str:
    """Why the lever is not where the hand wants it: the active cues and the force the hand
    would need (the pattern force the device renders against it, plus the friction's stiction
    to break it loose); "" when it follows."""
    lv, it = s.lever, s.intent
    if lv is None or it is None:
        return ""
    gap = it.position_m - lv.position_m
    if abs(gap) <= LEVER_GAP_M or abs(lv.velocity_m_s) > 0.005:
        return ""
    sc = s.scene
    cues = ", ".join(sc.cues) if sc is not None and sc.cues else "no cue"
    stiction = sc.friction.stiction_N if sc is not None and sc.friction is not None else 0.0
    # the device pushes with force_ref_N; moving toward the intent the hand must beat it
    against = max(-lv.force_ref_N if gap > 0 else lv.force_ref_N, 0.0)
    need = against + stiction
    where = "up" if gap > 0 else "down"
    return (
        f"the lever holds at {1e3 * lv.position_m:.1f} mm, {1e3 * abs(gap):.1f} mm short of the "
        f"intent: {cues}; the hand would need more than {need:.1f} N {where} the slot "
        f"(pattern {against:.1f} N + stiction {stiction:.1f} N)"
    )


def summary_html(s: Snapshot) -> str:
    """The mission's end: how it ended, time flown, SoC, fuel, time in each flow case, the cues
    that were active longest and the lever losses (as this view saw them)."""
    m = s.summary
    if m is None:
        return f'<div id="summary" style="{_FONT};color:#888">shown when the mission ends</div>'
    rows = [
        _row("end", html.escape(str(m["end"])), "summary-end"),
        _row("sim time", f"{m['sim_time_s']:.1f} s", "summary-time"),
    ]
    if "soc_final_pct" in m:
        rows.append(
            _row(
                "SoC final / min",
                f"{m['soc_final_pct']:.1f} / {m.get('soc_min_pct', math.nan):.1f} %",
                "summary-soc",
            )
        )
    if "fuel_used_kg" in m:
        rows.append(_row("fuel used", f"{m['fuel_used_kg']:.2f} kg", "summary-fuel"))
    flows = " ".join(f"{c}: {t:.0f} s" for c, t in m["flow_time_s"].items()) or "-"
    cues = " ".join(f"{c}: {t:.0f} s" for c, t in list(m["cue_time_s"].items())[:6]) or "-"
    rows += [
        f'<div>flow cases: <span id="summary-flow">{html.escape(flows)}</span></div>',
        f'<div>cues: <span id="summary-cues">{html.escape(cues)}</span></div>',
        _row("lever losses", str(m["lever_losses"]), "summary-losses"),
    ]
    if m.get("failures"):
        rows.append(_row("failures", html.escape(", ".join(m["failures"])), "summary-failures"))
    return f'<div id="summary" style="{_FONT}">{"".join(rows)}</div>'


def bus_html(s: Snapshot, mode: str = "live", scene: tuple[float, bool] | None = None) -> str:
    """Peers present (liveliness), per-key message rate, age of the newest, losses, rejections;
    `scene`: the rate the 3D scene is sent at, and whether that is the light tabs' rate (every
    tab said it draws its 3D view light: web/app.py `WebApp.scene_sending`)."""
    if mode == "replay":
        peers = '<div id="peers">replay: no live peers</div>'
    else:
        dots = "".join(
            f'<span style="margin-right:6px"><span style="color:{"#2a8" if s.peers.get(p) else "#c33"}">'
            f"&#9679;</span> {p}</span>"
            for p in PEERS
        )
        peers = f'<div id="peers">{dots}</div>'
    rows = ['<tr><th align="left">key</th><th>Hz</th><th>age ms</th><th>lost</th><th>rej</th></tr>']
    for key, st in s.stats.items():
        age = st["age_ms"]
        age_txt = "-" if not math.isfinite(age) else f"{age:.0f}"
        rej_style = ' style="color:#c33"' if st["rejected"] else ""
        lost = st["lost"] if st["lost"] >= 0 else "-"  # a stream inside host/observer
        rows.append(
            f"<tr><td>{html.escape(key)}</td><td align=right>{st['rate_Hz']:.0f}</td>"
            f"<td align=right>{age_txt}</td><td align=right>{lost}</td>"
            f"<td align=right{rej_style}>{st['rejected']}</td></tr>"
        )
    lag = (
        f"<div>host - lever lag: <b id='lag'>{1e3 * s.lever_host_lag_s:.0f} ms</b> (sim time)</div>"
        if s.lever_host_lag_s is not None
        else ""
    )
    table = f'<table id="bus-health" style="width:100%;font-size:11px">{"".join(rows)}</table>'
    if any(f"in {OBSERVER})" in key for key in s.stats):
        table += (
            f"<div style='font-size:11px;color:#555'>A stream marked <i>in {OBSERVER}</i> comes "
            "inside the host's frames (a few of its messages, the host's newest at each): its "
            "Hz is its publisher's own, from its seq. <i>read by the host</i>: what the host "
            "received of it a second, and rejected. Losses by seq are not counted there.</div>"
        )
    sent = ""
    if scene is not None:
        why = "every tab draws it light" if scene[1] else "a tab draws it in full"
        sent = f"<div>3D scene sent at <b id='scene-rate'>{scene[0]:g} Hz</b> ({why})</div>"
    return f'<div style="{_FONT}">{peers}{table}{lag}{sent}</div>'


def events_html(s: Snapshot) -> str:
    items = "".join(f"<div>{html.escape(e)}</div>" for e in s.events) or "<div>-</div>"
    return f'<div id="events" style="{_FONT};font-size:11px">{items}</div>'
