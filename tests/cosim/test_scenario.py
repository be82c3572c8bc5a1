"""Scenario loading: the built-ins load; twenty malformed files fail naming file, field and line, exit 2."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.cli import main
from cosim.contracts.errors import UserError
from cosim.host.scenario import builtin_names, load_scenario, parse_scenario

GOOD = """\
name = "t"
seed = 1

[initial]
soc_norm = 0.8
fuel_kg = 40.0

[rates]
exchange_Hz = 100
jsbsim_Hz = 120

[lever]
pilot = "scripted"
cues = true
hand = "b"

[[pilot.profile]]
phase = "takeoff"
demand_W = 200e3

[[pilot.profile]]
phase = "cruise"
after_s = 10.0
demand_W = 80e3

[[failures]]
failure = "generator"
t_s = 100.0
"""


def test_builtins_load():
    names = builtin_names()
    assert "default" in names and "short" in names
    for name in names:
        s = load_scenario(name)
        assert s.name == name
        assert s.profile if s.pilot == "scripted" else s.pilot in ("web", "external")
        assert s.flight_plan().names[0] == "takeoff"
    assert load_scenario("fly").pilot == "web"
    assert load_scenario(None).name == "default"


def test_good_file_values(tmp_path):
    f = tmp_path / "good.toml"
    f.write_text(GOOD)
    s = load_scenario(f)
    assert (s.seed, s.soc0_norm, s.fuel0_kg, s.hand, s.cues_on) == (1, 0.8, 40.0, "b", True)
    assert s.exchange_ticks == 100
    assert s.profile[1].phase == "cruise" and s.profile[1].after_s == 10.0
    assert s.failures[0].failure == "generator" and s.failures[0].t_s == 100.0


def test_default_mission_has_the_segments_the_issue_asks_for():
    s = load_scenario(None)
    phases = {p.phase for p in s.profile}
    assert {"takeoff", "climb", "cruise", "descent", "approach"} <= phases
    assert any(p.demand_W < 0 for p in s.profile if p.phase == "descent")  # regeneration
    assert any(f.failure == "ice" and f.action == "inject" for f in s.failures)
    assert s.max_time_s >= 20 * 60


# (description, replace-this, with-this, field named in the message, line of the bad field)
BAD = [
    ("unknown top-level field", "seed = 1", "seed = 1\nspeed = 3", "'speed'", 3),
    (
        "unknown field in a table",
        "fuel_kg = 40.0",
        "fuel_kg = 40.0\nfuel_l = 3",
        "'initial.fuel_l'",
        7,
    ),
    ("seed is a string", "seed = 1", 'seed = "one"', "'seed'", 2),
    ("seed negative", "seed = 1", "seed = -1", "'seed'", 2),
    ("soc above 1", "soc_norm = 0.8", "soc_norm = 1.5", "'initial.soc_norm'", 5),
    ("soc is a bool", "soc_norm = 0.8", "soc_norm = true", "'initial.soc_norm'", 5),
    ("fuel negative", "fuel_kg = 40.0", "fuel_kg = -4.0", "'initial.fuel_kg'", 6),
    (
        "exchange rate not dividing the tick",
        "exchange_Hz = 100",
        "exchange_Hz = 300",
        "'rates.exchange_Hz'",
        9,
    ),
    ("jsbsim rate too low", "jsbsim_Hz = 120", "jsbsim_Hz = 5", "'rates.jsbsim_Hz'", 10),
    ("unknown pilot", 'pilot = "scripted"', 'pilot = "robot"', "'lever.pilot'", 13),
    ("cues not a bool", "cues = true", 'cues = "yes"', "'lever.cues'", 14),
    ("unknown hand set", 'hand = "b"', 'hand = "z"', "'lever.hand'", 15),
    (
        "unknown phase in profile",
        'phase = "cruise"',
        'phase = "hover"',
        "'pilot.profile[1].phase'",
        22,
    ),
    (
        "demand beyond the motor",
        "demand_W = 80e3",
        "demand_W = 500e3",
        "'pilot.profile[1].demand_W'",
        24,
    ),
    (
        "profile point missing demand",
        "after_s = 10.0\ndemand_W = 80e3",
        "after_s = 10.0",
        "'pilot.profile[1]'",
        21,
    ),
    (
        "unknown field in a profile point",
        "after_s = 10.0",
        "after_s = 10.0\nrate = 2",
        "'pilot.profile[1].rate'",
        24,
    ),
    ("unknown failure", 'failure = "generator"', 'failure = "wing"', "'failures[0].failure'", 27),
    ("failure time negative", "t_s = 100.0", "t_s = -1.0", "'failures[0].t_s'", 28),
    ("failure with no time", "t_s = 100.0", "", "'failures[0]'", 26),
    (
        "initial is not a table",
        "[initial]\nsoc_norm = 0.8\nfuel_kg = 40.0\n",
        "initial = 3\n",
        "'initial'",
        4,
    ),
]


@pytest.mark.parametrize(("what", "old", "new", "field", "line"), BAD, ids=[b[0] for b in BAD])
def test_malformed_scenario_fails_with_file_field_line_and_exit_2(
    tmp_path, capsys, what, old, new, field, line
):
    assert old in GOOD, what
    f = tmp_path / "bad.toml"
    f.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(UserError) as info:
        load_scenario(f)
    msg = str(info.value)
    assert field in msg, msg
    assert f"{f}:{line}:" in msg or f"{f}:{line} " in msg, msg
    assert info.value.exit_code == 2
    # the same through the command line: the message, no traceback, exit code 2
    assert main(["run", str(f), "--mode", "in-process", "--no-web", "--json"]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err


def test_not_toml_and_missing_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("name = \n")
    with pytest.raises(UserError, match="not valid TOML"):
        load_scenario(f)
    with pytest.raises(UserError, match="no such file"):
        load_scenario(tmp_path / "nope.toml")


def test_scripted_pilot_needs_a_profile():
    with pytest.raises(UserError, match=r"pilot\.profile"):
        parse_scenario('name = "x"\n', "x.toml")
    assert parse_scenario('[lever]\npilot = "web"\n', "w.toml").pilot == "web"


@pytest.mark.parametrize(
    ("table", "line", "what"),
    [
        (
            '[[phases]]\nphase = "takeoff"\n\n[[phases]]\nphase = "climb"\naltitude_m = 99999.0\n',
            6,
            "altitude_m",
        ),
        ('[[phases]]\nphase = "takeoff"\n\n[[phases]]\nphase = "climb"\nfoo = 1\n', 4, "foo"),
        ('[[phases]]\nphase = "cruise"\nduration_s = 10.0\n', 1, "takeoff"),
    ],
)
def test_a_bad_flight_plan_names_the_phase_and_line(tmp_path, table, line, what):
    f = tmp_path / "plan.toml"
    f.write_text(GOOD + "\n" + table)
    first = GOOD.count("\n") + 1  # the line the appended tables start on
    with pytest.raises(UserError) as info:
        load_scenario(f)
    msg = str(info.value)
    assert f"{f}:{first + line}" in msg and what in msg, msg


_VALUES = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=8),
    st.lists(st.integers(0, 3), max_size=3),
)
_FIELDS = [
    ("", "seed"),
    ("", "max_time_s"),
    ("", "name"),
    ("initial", "soc_norm"),
    ("initial", "fuel_kg"),
    ("initial", "lever_position_m"),
    ("rates", "exchange_Hz"),
    ("rates", "jsbsim_Hz"),
    ("lever", "pilot"),
    ("lever", "cues"),
    ("lever", "hand"),
    ("pilot", "hand_speed_m_s"),
    ("initial", "bogus"),
    ("", "phases"),
    ("", "failures"),
]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(_FIELDS), _VALUES), min_size=1, max_size=4))
def test_any_mangled_scenario_loads_or_fails_with_a_user_error(changes):
    """Whatever the values, the loader answers with a Scenario or a UserError, never a crash."""
    import tomllib

    data = tomllib.loads(GOOD)
    for (table, key), value in changes:
        target = data if not table else data.setdefault(table, {})
        target[key] = value
    try:
        text = _dump(data)
    except ValueError:  # a value TOML cannot spell (NaN keys etc.): nothing to test
        return
    try:
        parse_scenario(text, "fuzz.toml")
    except UserError as exc:
        assert str(exc).startswith("scenario fuzz.toml")


def _dump(data: dict) -> str:
    """A tiny TOML writer for the fuzz test (tables, arrays of tables, scalars, lists)."""
    import json
    import math as m

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            if m.isnan(v):
                return "nan"
            if m.isinf(v):
                return "inf" if v > 0 else "-inf"
            return repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list) and all(not isinstance(x, dict) for x in v):
            return "[" + ", ".join(val(x) for x in v) + "]"
        raise ValueError(v)

    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict) or (
            isinstance(v, list) and v and all(isinstance(x, dict) for x in v)
        ):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {val(v)}")
    for k, v in tables:
        if isinstance(v, dict):
            sub = [
                (kk, vv)
                for kk, vv in v.items()
                if isinstance(vv, list) and vv and all(isinstance(x, dict) for x in vv)
            ]
            lines.append(f"[{k}]")
            lines += [f"{kk} = {val(vv)}" for kk, vv in v.items() if (kk, vv) not in sub]
            for kk, vv in sub:
                for item in vv:
                    lines.append(f"[[{k}.{kk}]]")
                    lines += [f"{a} = {val(b)}" for a, b in item.items()]
        else:
            for item in v:
                lines.append(f"[[{k}]]")
                lines += [f"{a} = {val(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"
