"""Workload experiments: definition, trials, runner, metrics, statistics, report and plots.

An experiment is a set of factors (cues on or off, pattern parameter sets, hand set a/b/c,
pilot parameters, scenario variants, failure timing), crossed into conditions, each run
`repetitions` times with its own seed. A trial is one mission, run in-process with
`cosim.mission.run_mission` and the workload pilot of `cosim.workload_pilot`, measured by an
observer at every exchange step. Defined in TOML (`load_experiment`) or in Python
(`Experiment(...)`); docs/experiments.md lists every field.

Reproducible: a trial's seed is a hash of the experiment seed, the condition and the
repetition, never of the order or of the worker that ran it, so the same definition gives the
same rows with any `jobs`. Resumable: each finished trial is written as one JSON file
(atomically), and a rerun into the same directory skips the trials already there.

Outputs in the run directory: `results.csv` (one row per trial, pandas reads it),
`summary.csv` (per condition and metric: n, mean, sd, 95 % CI), `effects.csv` (the contrast
factor's effect sizes), `report.md`, `report.html`, `<name>.png` and `plots/<metric>.png`.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import html
import io
import itertools
import json
import math
import os
import random
import re
import sys
import time
import tomllib
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from cosim.errors import ParameterError, UserError
from cosim.workload_pilot import WorkloadPilot, WorkloadPilotParams, pilot_param_names
from lever.mapping import PowerLeverMap

HANDS = ("a", "b", "c")
FACTOR_KINDS = ("cues", "hand", "patterns", "scenario", "failure_time_s")
"""Factors by name; pilot parameters are factors named `pilot.<channel>.<parameter>`."""

METRICS: dict[str, str] = {
    "time_beyond_powera_s": "time with the demand beyond the power available (s)",
    "energy_beyond_powera_kJ": "energy demanded beyond the power available (kJ)",
    "reaction_time_s": "mean reaction time, cue onset to the pilot's response (s)",
    "cues_total": "cue episodes (demand beyond powera; battery low while assisting the ICE)",
    "cues_missed": "cue episodes with no response within the window",
    "lever_reversals": "lever reversals (turning points beyond 1 mm)",
    "lever_path_m": "lever path length (m)",
    "mean_force_N": "mean absolute force at the handle (N)",
    "effort_N_s": "effort: time integral of the absolute handle force (N s)",
    "hand_work_J": "work done by the hand on the lever, absolute (J)",
    "soc_min_norm": "lowest state of charge",
    "soc_end_norm": "state of charge at the end",
    "fuel_used_kg": "fuel used (kg)",
    "force_rms_error_N": "RMS force-tracking error, reference - measured (N)",
}
"""Every metric of a trial row, with its description (the report's legend)."""

PLOT_METRICS = (
    "time_beyond_powera_s",
    "energy_beyond_powera_kJ",
    "reaction_time_s",
    "cues_missed",
    "soc_min_norm",
    "mean_force_N",
)
"""The metrics in the overview figure."""


# --- definition ----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class MetricParams:
    """How the cue-response metrics are scored."""

    response_window_s: float = 10.0
    """A cue with no response this long after its onset counts as missed."""
    response_drop_m: float = 0.002
    """A response: the pilot's intent (or the lever) moves this far aft of its peak since onset."""
    merge_gap_s: float = 2.0
    """A condition must be off this long before its next onset counts as a new cue."""
    tolerance_W: float = 1000.0
    """Demand counts as beyond the power available when it exceeds it by more than this."""
    assist_W: float = 1000.0
    """The battery counts as assisting when it discharges more than this."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0:
                raise ParameterError(f"invalid parameter metrics.{f.name}={v!r}: must be >= 0")


@dataclass(frozen=True)
class Experiment:
    """An experiment: factors crossed into conditions, repetitions, seeds, order."""

    name: str
    factors: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    repetitions: int = 3
    seed: int = 0
    scenario: str | Mapping[str, Any] = "default"
    """A built-in experiment scenario (cosim/experiments/scenarios/), a built-in mission, a
    TOML path (relative to the experiment file), or a table of scenario fields."""
    description: str = ""
    order: str = "random"
    """"random" (shuffled from the seed) or "given" (conditions in turn)."""
    contrast: str = "cues"
    """The factor whose levels the effect sizes compare (first level against the second)."""
    pilot: Mapping[str, Any] = field(default_factory=dict)
    """Fixed pilot parameters, dotted names (e.g. "visual.scan_interval_s")."""
    patterns: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Named pattern parameter sets (fields of lever.cues.CueParams) for the patterns factor."""
    max_time_s: float | None = None
    """Cap on each trial's simulated time (None: the scenario's own)."""
    metrics: MetricParams = field(default_factory=MetricParams)
    seeds: Sequence[int] | None = None
    """Explicit trial seeds, one a repetition, the same for every condition (common random
    numbers: the conditions differ only in their factors); None: seeds hashed from `seed`."""
    source: str = "<python>"
    base_dir: str = "."

    def __post_init__(self) -> None:
        _validate(self)

    # -- identity ----------------------------------------------------------------------------

    def canonical(self) -> dict[str, Any]:
        """The definition as plain data (what the run directory records and hashes)."""
        return {
            "name": self.name,
            "description": self.description,
            "factors": {k: list(v) for k, v in self.factors.items()},
            "repetitions": self.repetitions,
            "seed": self.seed,
            "scenario": self.scenario if isinstance(self.scenario, str) else dict(self.scenario),
            "order": self.order,
            "contrast": self.contrast,
            "pilot": dict(self.pilot),
            "patterns": {k: dict(v) for k, v in self.patterns.items()},
            "max_time_s": self.max_time_s,
            "metrics": dataclasses.asdict(self.metrics),
            "seeds": list(self.seeds) if self.seeds is not None else None,
        }

    def digest(self) -> str:
        text = json.dumps(self.canonical(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def conditions(self) -> list[dict[str, Any]]:
        """Every combination of factor levels, in the order the factors are given."""
        names = list(self.factors)
        levels = [list(self.factors[n]) for n in names]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*levels)]

    def trials(self) -> list[Trial]:
        """Every trial, in run order (shuffled from the seed when order is "random")."""
        out = []
        for ci, cond in enumerate(self.conditions()):
            for rep in range(self.repetitions):
                key = condition_key(cond)
                out.append(
                    Trial(
                        trial_id=f"c{ci:03d}-r{rep:02d}",
                        condition_index=ci,
                        condition=cond,
                        label=condition_label(cond),
                        rep=rep,
                        seed=int(self.seeds[rep])
                        if self.seeds is not None
                        else trial_seed(self.seed, key, rep),
                    )
                )
        if self.order == "random":
            random.Random(self.seed).shuffle(out)
        return [dataclasses.replace(t, order=i) for i, t in enumerate(out)]


@dataclass(frozen=True, slots=True)
class Trial:
    trial_id: str
    condition_index: int
    condition: dict[str, Any]
    label: str
    rep: int
    seed: int
    order: int = 0


def condition_key(cond: Mapping[str, Any]) -> str:
    return json.dumps(cond, sort_keys=True, default=str)


def condition_label(cond: Mapping[str, Any]) -> str:
    """A readable name: "cues=on, hand=a"."""
    parts = []
    for k, v in cond.items():
        if isinstance(v, bool):
            v = "on" if v else "off"
        parts.append(f"{k.removeprefix('pilot.')}={v}")
    return ", ".join(parts) or "all"


def trial_seed(seed: int, key: str, rep: int) -> int:
    """A 31-bit seed from the experiment seed, the condition and the repetition only."""
    h = hashlib.sha256(f"{seed}|{key}|{rep}".encode()).digest()
    return int.from_bytes(h[:4], "big") & 0x7FFFFFFF


def _fail(exp_source: str, where: str, what: str) -> UserError:
    return UserError(f"experiment {exp_source}: {where}: {what}")


def _validate(e: Experiment) -> None:
    src = e.source
    if not isinstance(e.name, str) or not e.name.strip():
        raise _fail(src, "name", "must be a non-empty string")
    if not re.fullmatch(r"[A-Za-z0-9_.\-]+", e.name):
        raise _fail(src, "name", f"{e.name!r}: use letters, digits, '-', '_' and '.' only")
    if not isinstance(e.repetitions, int) or isinstance(e.repetitions, bool) or e.repetitions < 1:
        raise _fail(src, "repetitions", f"{e.repetitions!r}: must be an integer >= 1")
    if not isinstance(e.seed, int) or isinstance(e.seed, bool) or e.seed < 0:
        raise _fail(src, "seed", f"{e.seed!r}: must be an integer >= 0")
    if e.seeds is not None:
        if (
            not isinstance(e.seeds, (list, tuple))
            or not e.seeds
            or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in e.seeds)
        ):
            raise _fail(src, "seeds", f"{e.seeds!r}: must be a non-empty array of integers >= 0")
        if len(e.seeds) != e.repetitions:
            raise _fail(
                src,
                "seeds",
                f"{len(e.seeds)} seeds for {e.repetitions} repetitions: give one a repetition "
                "(or leave repetitions out)",
            )
    if e.order not in ("random", "given"):
        raise _fail(src, "order", f'{e.order!r}: must be "random" or "given"')
    if e.max_time_s is not None and (
        not isinstance(e.max_time_s, (int, float))
        or isinstance(e.max_time_s, bool)
        or not e.max_time_s > 0
    ):
        raise _fail(src, "max_time_s", f"{e.max_time_s!r}: must be a number > 0")
    if not isinstance(e.scenario, (str, Mapping)):
        raise _fail(src, "scenario", "must be a scenario name, a path or a table")
    if not isinstance(e.factors, Mapping):
        raise _fail(src, "factors", "must be a table of factor = [levels]")
    known_pilot = set(pilot_param_names())
    for name, levels in e.factors.items():
        where = f"factors.{name}"
        if not isinstance(levels, (list, tuple)) or not levels:
            raise _fail(src, where, "must be a non-empty array of levels")
        if len({json.dumps(v, sort_keys=True, default=str) for v in levels}) != len(levels):
            raise _fail(src, where, f"repeated level in {list(levels)!r}")
        if name == "cues":
            bad = [v for v in levels if not isinstance(v, bool)]
            if bad:
                raise _fail(src, where, f"{bad[0]!r}: levels must be true or false")
        elif name == "hand":
            bad = [v for v in levels if v not in HANDS]
            if bad:
                raise _fail(src, where, f"{bad[0]!r} is not a hand set (a, b, c)")
        elif name == "patterns":
            bad = [v for v in levels if v != "default" and v not in e.patterns]
            if bad:
                have = ", ".join(["default", *e.patterns])
                raise _fail(src, where, f"{bad[0]!r} is not a pattern set (defined: {have})")
        elif name == "scenario":
            bad = [v for v in levels if not isinstance(v, (str, Mapping))]
            if bad:
                raise _fail(src, where, f"{bad[0]!r}: levels must be scenario names or paths")
        elif name == "failure_time_s":
            bad = [
                v
                for v in levels
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0
            ]
            if bad:
                raise _fail(src, where, f"{bad[0]!r}: levels must be times in s >= 0")
        elif name.startswith("pilot."):
            param = name.removeprefix("pilot.")
            if param not in known_pilot:
                raise _fail(
                    src, where, f"unknown pilot parameter (known: {', '.join(sorted(known_pilot))})"
                )
            for v in levels:
                try:
                    WorkloadPilotParams().with_overrides({param: v})
                except ParameterError as exc:
                    raise _fail(src, where, str(exc)) from None
        else:
            kinds = ", ".join([*FACTOR_KINDS, "pilot.<channel>.<parameter>"])
            raise _fail(src, where, f"unknown factor (known: {kinds})")
    if e.contrast not in e.factors:
        raise _fail(
            src, "contrast", f"{e.contrast!r} is not one of the factors ({', '.join(e.factors)})"
        )
    if len(e.factors[e.contrast]) < 2:
        raise _fail(src, f"factors.{e.contrast}", "the contrast factor needs two levels")
    try:
        WorkloadPilotParams().with_overrides(dict(e.pilot))
    except ParameterError as exc:
        raise _fail(src, "pilot", str(exc)) from None
    from lever.cues import CueParams

    for pname, overrides in e.patterns.items():
        try:
            CueParams(**dict(overrides))
        except TypeError as exc:
            known = ", ".join(f.name for f in dataclasses.fields(CueParams))
            raise _fail(src, f"patterns.{pname}", f"{exc} (known: {known})") from None
        except ParameterError as exc:
            raise _fail(src, f"patterns.{pname}", str(exc)) from None


# --- loading TOML --------------------------------------------------------------------------

TOP_KEYS = {
    "name",
    "description",
    "seed",
    "repetitions",
    "order",
    "contrast",
    "scenario",
    "max_time_s",
    "factors",
    "pilot",
    "patterns",
    "metrics",
    "seeds",
}


def builtin_experiments() -> list[str]:
    return sorted(
        p.name.removesuffix(".toml")
        for p in resources.files("cosim.experiments").iterdir()
        if p.name.endswith(".toml")
    )


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _line_of(text: str, key: str) -> int | None:
    last = key.split(".")[-1]
    pat = re.compile(rf"^\s*(\"?){re.escape(last)}\1\s*=|^\s*\[\s*.*{re.escape(last)}\s*\]")
    for n, line in enumerate(text.splitlines(), start=1):
        if pat.search(line):
            return n
    return None


def parse_experiment(text: str, source: str = "<string>", base_dir: str = ".") -> Experiment:
    """Check an experiment's TOML text; every message names `source` and, where it can, the line."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"experiment {source}: not valid TOML: {exc}") from None
    try:
        return experiment_from_dict(data, source, base_dir)
    except UserError as exc:
        msg = str(exc)
        m = re.match(rf"experiment {re.escape(source)}: ([A-Za-z0-9_.\-]+):", msg)
        if m:
            line = _line_of(text, m.group(1))
            if line:
                msg = msg.replace(f"experiment {source}:", f"experiment {source}:{line}:", 1)
        raise UserError(msg) from None


def experiment_from_dict(
    data: Mapping[str, Any], source: str = "<dict>", base_dir: str = "."
) -> Experiment:
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise _fail(source, unknown[0], f"unknown field (known: {', '.join(sorted(TOP_KEYS))})")
    if "name" not in data:
        raise _fail(source, "name", "missing (every experiment needs a name)")
    for key in ("factors", "pilot", "patterns", "metrics"):
        if key in data and not isinstance(data[key], Mapping):
            raise _fail(source, key, f"must be a table ([{key}])")
    factors_raw = dict(data.get("factors", {}))
    factors: dict[str, Any] = {}
    for k, v in factors_raw.items():
        if k == "pilot" and isinstance(v, Mapping):
            for pk, pv in _flatten(v).items():
                factors[f"pilot.{pk}"] = pv
        else:
            factors[k] = v
    metrics_raw = dict(data.get("metrics", {}))
    known_m = {f.name for f in dataclasses.fields(MetricParams)}
    for k in metrics_raw:
        if k not in known_m:
            raise _fail(
                source, f"metrics.{k}", f"unknown field (known: {', '.join(sorted(known_m))})"
            )
    patterns = data.get("patterns", {})
    for pname, ptable in patterns.items():
        if not isinstance(ptable, Mapping):
            raise _fail(source, f"patterns.{pname}", "must be a table of CueParams fields")
    try:
        metrics = MetricParams(**metrics_raw)
    except ParameterError as exc:
        raise _fail(source, "metrics", str(exc)) from None
    return Experiment(
        name=data["name"],
        description=data.get("description", ""),
        factors=factors,
        repetitions=data.get(
            "repetitions", len(data["seeds"]) if isinstance(data.get("seeds"), list) else 3
        ),
        seeds=data.get("seeds"),
        seed=data.get("seed", 0),
        scenario=data.get("scenario", "default"),
        order=data.get("order", "random"),
        contrast=data.get("contrast", "cues"),
        pilot=_flatten(data.get("pilot", {})),
        patterns={k: dict(v) for k, v in patterns.items()},
        max_time_s=data.get("max_time_s"),
        metrics=metrics,
        source=source,
        base_dir=base_dir,
    )


def load_experiment(name_or_path: str | Path) -> Experiment:
    """A built-in experiment by name (`haptic-vs-visual`) or a TOML file."""
    s = str(name_or_path)
    p = Path(s)
    if not p.suffix and s in builtin_experiments():
        text = resources.files("cosim.experiments").joinpath(f"{s}.toml").read_text("utf-8")
        return parse_experiment(text, f"<built-in {s}>", base_dir="")
    try:
        text = p.read_text("utf-8")
    except FileNotFoundError:
        names = ", ".join(builtin_experiments())
        raise UserError(f"experiment {s}: no such file (built-in experiments: {names})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"experiment {s}: cannot read: {exc}") from None
    return parse_experiment(text, s, base_dir=str(p.parent))


# --- scenarios of a trial ------------------------------------------------------------------


def _builtin_variant_names() -> list[str]:
    d = resources.files("cosim.experiments.scenarios")
    return sorted(p.name.removesuffix(".toml") for p in d.iterdir() if p.name.endswith(".toml"))


def resolve_scenario(exp: Experiment, spec: str | Mapping[str, Any]) -> Any:
    """A cosim.scenario.Scenario from a variant name, a mission name, a path or a table."""
    from cosim import scenario as sc

    if isinstance(spec, Mapping):
        return sc.parse_scenario(_to_toml(spec), f"{exp.source} [scenario]")
    if spec in _builtin_variant_names():
        text = (
            resources.files("cosim.experiments.scenarios")
            .joinpath(f"{spec}.toml")
            .read_text("utf-8")
        )
        return sc.parse_scenario(text, f"<experiment scenario {spec}>")
    p = Path(spec)
    if p.suffix and not p.is_absolute() and exp.base_dir:
        p = Path(exp.base_dir) / p
    return sc.load_scenario(p if p.suffix else spec)


def _to_toml(d: Mapping[str, Any], prefix: str = "") -> str:
    """A small TOML writer for scenario tables (scalars, tables, arrays of tables)."""
    lines: list[str] = []
    tables: list[tuple[str, Mapping[str, Any]]] = []
    arrays: list[tuple[str, list[Mapping[str, Any]]]] = []
    for k, v in d.items():
        if isinstance(v, Mapping):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in tables:
        lines.append(f"[{prefix}{k}]")
        lines.append(_to_toml(v, f"{prefix}{k}."))
    for k, items in arrays:
        for item in items:
            lines.append(f"[[{prefix}{k}]]")
            lines.append(_to_toml(item, f"{prefix}{k}."))
    return "\n".join(lines)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise UserError(f"scenario table: cannot write {v!r}")


def trial_scenario(exp: Experiment, trial: Trial) -> Any:
    """The scenario of one trial: the base (or the scenario level) with the factors applied."""
    cond = trial.condition
    scen = resolve_scenario(exp, cond.get("scenario", exp.scenario))
    changes: dict[str, Any] = {"seed": trial.seed}
    if "cues" in cond:
        changes["cues_on"] = bool(cond["cues"])
    if "hand" in cond:
        changes["hand"] = cond["hand"]
    if exp.max_time_s is not None:
        changes["max_time_s"] = min(float(exp.max_time_s), scen.max_time_s)
    if "failure_time_s" in cond:
        if not scen.failures:
            raise UserError(
                f"experiment {exp.source}: factors.failure_time_s: scenario {scen.source} "
                "injects no failure to move"
            )
        first = scen.failures[0]
        moved = dataclasses.replace(first, t_s=float(cond["failure_time_s"]), phase=None)
        changes["failures"] = (moved, *scen.failures[1:])
    return scen.replace(**changes)


def check_scenarios(exp: Experiment) -> None:
    """Read every condition's scenario once, so a bad one fails before any trial runs."""
    seen: set[str] = set()
    for ci, cond in enumerate(exp.conditions()):
        key = json.dumps(
            [cond.get("scenario", exp.scenario), cond.get("failure_time_s")],
            sort_keys=True,
            default=str,
        )
        if key in seen:
            continue
        seen.add(key)
        trial_scenario(exp, Trial(f"c{ci:03d}", ci, cond, condition_label(cond), 0, 0))


def trial_pilot_params(exp: Experiment, trial: Trial) -> WorkloadPilotParams:
    overrides = dict(exp.pilot)
    for k, v in trial.condition.items():
        if k.startswith("pilot."):
            overrides[k.removeprefix("pilot.")] = v
    return WorkloadPilotParams().with_overrides(overrides)


def scenario_profile(scen: Any) -> Callable[..., float]:
    """The scenario's power-demand profile as a function of (t_s, aircraft).

    Read exactly as the scripted pilot reads it (cosim.pilots.ScriptedPilot.demand_W): per
    phase, a demand from `after_s` into the phase on; the last demand holds until the new
    phase's first point; 0 W before any.
    """
    from cosim.pilots import ScriptedPilot

    sp = ScriptedPilot(scen.profile)
    state = {"phase": None, "t0": 0.0, "demand": 0.0}

    def demand_W(t_s: float, aircraft: Any = None) -> float:
        phase = getattr(aircraft, "phase", "")
        if phase != state["phase"]:
            state["phase"], state["t0"] = phase, t_s
        d = sp.demand_W(phase, t_s - state["t0"])
        if d is not None:
            state["demand"] = d
        return state["demand"]

    return demand_W


# --- metrics of a trial --------------------------------------------------------------------


@dataclass(slots=True)
class _Episode:
    kind: str
    onset_s: float
    peak_m: float
    last_true_s: float
    response_s: float | None = None
    missed: bool = False


class TrialMeter:
    """Observer of one trial: called every exchange step, accumulates the metrics.

    `intent_m()` (optional) gives the pilot's current intended position; without it (a person
    at a real lever) responses are read from the lever position.
    """

    def __init__(
        self,
        params: MetricParams | None = None,
        intent_m: Callable[[], float | None] | None = None,
        lever_map: PowerLeverMap | None = None,
    ) -> None:
        self.p = params or MetricParams()
        self._intent = intent_m
        self.lever_map = lever_map or PowerLeverMap()
        self.n = 0
        self.t_last: float | None = None
        self.beyond_s = 0.0
        self.beyond_J = 0.0
        self.path_m = 0.0
        self.reversals = 0
        self._turn_anchor: float | None = None
        self._turn_dir = 0
        self.force_abs_sum = 0.0
        self.effort = 0.0
        self.work = 0.0
        self.err_sq = 0.0
        self.soc_start: float | None = None
        self.soc_min = math.inf
        self.soc_end = math.nan
        self.fuel_start: float | None = None
        self.fuel_end = math.nan
        self.x_last: float | None = None
        self.episodes: list[_Episode] = []
        self._open: dict[str, _Episode] = {}
        self._last_true: dict[str, float] = {}
        self.t_end = 0.0

    def response_signal(self) -> str:
        return "intent" if self._intent is not None else "position"

    def __call__(
        self, step: int, t_s: float, aircraft: Any, pt: Any, scene: Any, lever: Any
    ) -> None:
        dt = 0.0 if self.t_last is None else t_s - self.t_last
        self.t_last = t_s
        self.t_end = t_s
        self.n += 1
        p = self.p
        if pt is not None:
            if self.soc_start is None:
                self.soc_start = pt.soc_norm
                self.fuel_start = pt.fuel_kg
            self.soc_min = min(self.soc_min, pt.soc_norm)
            self.soc_end = pt.soc_norm
            self.fuel_end = pt.fuel_kg
            excess = pt.powerd_W - pt.powera_W
            if excess > p.tolerance_W:
                self.beyond_s += dt
                self.beyond_J += excess * dt
        if lever is None:
            return
        x = lever.position_m
        f = lever.force_meas_N
        if self.x_last is not None:
            dx = x - self.x_last
            self.path_m += abs(dx)
            self.work += abs(f * dx)
        self.x_last = x
        self.force_abs_sum += abs(f)
        self.effort += abs(f) * dt
        self.err_sq += (lever.force_ref_N - f) ** 2
        self._turns(x)
        if pt is not None:
            self._cues(t_s, pt, x)

    def _turns(self, x: float) -> None:
        band = 0.001
        if self._turn_anchor is None:
            self._turn_anchor = x
            return
        if self._turn_dir >= 0 and x < self._turn_anchor - band:
            if self._turn_dir > 0:
                self.reversals += 1
            self._turn_dir, self._turn_anchor = -1, x
        elif self._turn_dir <= 0 and x > self._turn_anchor + band:
            if self._turn_dir < 0:
                self.reversals += 1
            self._turn_dir, self._turn_anchor = 1, x
        elif self._turn_dir > 0:
            self._turn_anchor = max(self._turn_anchor, x)
        elif self._turn_dir < 0:
            self._turn_anchor = min(self._turn_anchor, x)

    def _cues(self, t_s: float, pt: Any, x: float) -> None:
        p = self.p
        signal = None
        if self._intent is not None:
            signal = self._intent()
        if signal is None:
            signal = x
        conds = {
            "beyond_powera": pt.powerd_W - pt.powera_W > p.tolerance_W,
            "battery_low_assist": pt.bat_stat in ("low", "empty")
            and pt.battery_power_W > p.assist_W
            and pt.ice_available_W > 0.0,
        }
        for kind, on in conds.items():
            ep = self._open.get(kind)
            if on:
                if ep is None:
                    last = self._last_true.get(kind)
                    if last is None or t_s - last >= p.merge_gap_s:
                        ep = _Episode(kind, t_s, signal, t_s)
                        self._open[kind] = ep
                        self.episodes.append(ep)
                self._last_true[kind] = t_s
                if ep is not None:
                    ep.last_true_s = t_s
            if ep is None:
                continue
            if ep.response_s is None and not ep.missed:
                ep.peak_m = max(ep.peak_m, signal)
                if signal <= ep.peak_m - p.response_drop_m:
                    ep.response_s = t_s
                elif t_s - ep.onset_s >= p.response_window_s:
                    ep.missed = True
            if ep.response_s is not None or ep.missed:
                if not on and t_s - ep.last_true_s >= p.merge_gap_s:
                    del self._open[kind]
            elif not on and t_s - ep.last_true_s >= p.merge_gap_s:
                # the condition went away before the pilot responded or the window ran out:
                # neither a response nor a miss (censored)
                del self._open[kind]

    def metrics(self) -> dict[str, float]:
        n = max(self.n, 1)
        rts = [e.response_s - e.onset_s for e in self.episodes if e.response_s is not None]
        scored = [e for e in self.episodes if e.response_s is not None or e.missed]
        out = {
            "time_beyond_powera_s": self.beyond_s,
            "energy_beyond_powera_kJ": self.beyond_J / 1e3,
            "reaction_time_s": sum(rts) / len(rts) if rts else math.nan,
            "cues_total": float(len(scored)),
            "cues_missed": float(sum(1 for e in scored if e.missed)),
            "lever_reversals": float(self.reversals),
            "lever_path_m": self.path_m,
            "mean_force_N": self.force_abs_sum / n,
            "effort_N_s": self.effort,
            "hand_work_J": self.work,
            "soc_min_norm": self.soc_min if math.isfinite(self.soc_min) else math.nan,
            "soc_end_norm": self.soc_end,
            "fuel_used_kg": (self.fuel_start - self.fuel_end)
            if self.fuel_start is not None
            else math.nan,
            "force_rms_error_N": math.sqrt(self.err_sq / n),
        }
        for kind in ("beyond_powera", "battery_low_assist"):
            k_rts = [
                e.response_s - e.onset_s
                for e in self.episodes
                if e.kind == kind and e.response_s is not None
            ]
            out[f"rt_{kind}_s"] = sum(k_rts) / len(k_rts) if k_rts else math.nan
        return out


# --- one trial -----------------------------------------------------------------------------


def run_trial(exp: Experiment, trial: Trial) -> dict[str, Any]:
    """Run one trial in-process with the workload pilot; return its result row."""
    from cosim.mission import run_mission

    t0 = time.perf_counter()
    scen = trial_scenario(exp, trial)
    params = trial_pilot_params(exp, trial)
    pilot = WorkloadPilot(
        scenario_profile(scen),
        params,
        seed=trial.seed,
        log_every=10,
    )
    meter = TrialMeter(exp.metrics, intent_m=lambda: pilot.intent_now_m)
    kwargs: dict[str, Any] = {"mode": "in-process", "pilot": pilot, "observer": meter}
    pattern = trial.condition.get("patterns")
    if pattern is not None and pattern != "default":
        from lever.cues import CueParams

        kwargs["cue_params"] = CueParams(**dict(exp.patterns[pattern]))
    result = run_mission(scen, **kwargs)
    row = _row(trial, meter, getattr(result, "summary", {}) or {}, pilot.perception_counts())
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    return row


def _row(
    trial: Trial, meter: TrialMeter, summary: Mapping[str, Any], counts: Mapping[str, int]
) -> dict[str, Any]:
    row: dict[str, Any] = {
        "trial_id": trial.trial_id,
        "order": trial.order,
        "condition": trial.label,
        "condition_index": trial.condition_index,
        "rep": trial.rep,
        "seed": trial.seed,
    }
    for k, v in trial.condition.items():
        row[k] = v if not isinstance(v, Mapping) else json.dumps(v, sort_keys=True)
    row.update(meter.metrics())
    row["response_signal"] = meter.response_signal()
    row.update({f"pilot_{k}": v for k, v in counts.items()})
    row["sim_time_s"] = round(meter.t_end, 3)
    row["completed"] = bool(summary.get("completed", False))
    row["status"] = "ok"
    row["error"] = ""
    return row


def run_human_trial(
    exp: Experiment,
    trial: Trial,
    source: str = "web",
    run_id: str = "default",
    web_port: int | None = None,
    speed: float = 1.0,
    prompt: bool = True,
    stream: Any = None,
    listen: str = "tcp/127.0.0.1:7447",
    wait_s: float = 300.0,
    **mission_kwargs: Any,
) -> dict[str, Any]:
    """Run one trial in real time with a person flying it; return the same row as `run_trial`.

    source "web": the host starts the lever controller and the web view, and the person moves
    the view's virtual lever (the simulated hand, with the trial's hand set, follows the
    slider, so the force shown is the lever's answer). "device": the host listens on `listen`
    and waits up to `wait_s` for a lever controller with a real device
    (`cosim lever --mode realtime --device external`, docs/lever-protocol.md); the person moves
    the real lever. Responses are read from the lever position (no intent is known). With
    `prompt`, each trial waits for Enter once the view or the lever is up.
    """
    from cosim.mission import run_mission

    if source not in ("web", "device"):
        raise UserError(f'human source {source!r}: must be "web" or "device"')
    stream = stream or sys.stderr
    scen = trial_scenario(exp, trial).replace(pilot="web" if source == "web" else "external")
    meter = TrialMeter(exp.metrics, intent_m=None)
    say = f"trial {trial.order + 1}/{len(exp.trials())} ({trial.trial_id}): {trial.label}"

    def started(info: Mapping[str, Any]) -> None:
        where = info.get("web_url") or info.get("bus_endpoint") or listen
        stream.write(f"\n{say}, {scen.max_time_s:g} s of {scen.name}: {where}\n")
        if prompt:
            stream.write("press Enter to start ")
            stream.flush()
            sys.stdin.readline()
        stream.flush()

    if source == "device" and "link" not in mission_kwargs:
        from cosim.bus import BusConfig
        from cosim.links import RealtimeLink

        link = RealtimeLink(BusConfig(run=run_id, listen=(listen,)))
        stream.write(
            f"{say}: waiting for the lever on {listen} "
            f"(cosim lever --mode realtime --device external --run {run_id})\n"
        )
        stream.flush()
        if not link.wait_for_lever(wait_s):
            link.close()
            raise UserError(f"no lever controller came up on {listen} within {wait_s:g} s")
        mission_kwargs["link"] = link
    t0 = time.perf_counter()
    result = run_mission(
        scen,
        mode="realtime",
        pilot=None,
        observer=meter,
        web=source == "web",
        web_port=web_port,
        run_id=run_id,
        speed=speed,
        on_start=started,
        **mission_kwargs,
    )
    row = _row(trial, meter, getattr(result, "summary", {}) or {}, {})
    row["pilot"] = f"human-{source}"
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    return row


def run_human_experiment(
    exp: Experiment,
    out_dir: str | Path | None = None,
    source: str = "web",
    run_id: str = "default",
    fresh: bool = False,
    **kwargs: Any,
) -> ExperimentRun:
    """The experiment with a person at the lever: trials one at a time, in the random order."""
    import functools

    out = (
        Path(out_dir) if out_dir is not None else Path("experiments") / f"{exp.name}-human-{source}"
    )
    fn = functools.partial(run_human_trial, source=source, run_id=run_id, **kwargs)
    return run_experiment(exp, out, jobs=1, progress=True, fresh=fresh, trial_fn=fn)


# --- the runner ----------------------------------------------------------------------------


class Progress:
    """A progress bar on stderr: redrawn in place on a terminal, a line per trial otherwise."""

    def __init__(self, total: int, done: int = 0, stream: Any = None, enabled: bool = True) -> None:
        self.total = total
        self.done = done
        self.start_done = done
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.failed = 0

    def update(self, label: str = "", ok: bool = True) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if not self.enabled:
            return
        width = 30
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * round(frac * width) + "." * (width - round(frac * width))
        ran = self.done - self.start_done
        el = time.perf_counter() - self.t0
        eta = el / ran * (self.total - self.done) if ran else 0.0
        fail = f", {self.failed} failed" if self.failed else ""
        text = (
            f"[{bar}] {self.done}/{self.total} trials{fail}  {el:5.0f} s  eta {eta:4.0f} s  {label}"
        )
        if self.tty:
            self.stream.write("\r\x1b[K" + text[:160])
            if self.done >= self.total:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


@dataclass
class ExperimentRun:
    """What `run_experiment` did: the run directory, its rows and the trial counts."""

    out_dir: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: int
    report_path: Path
    figure_path: Path | None
    trials_wall_s: float = 0.0
    """Wall time of the trials alone (worker start-up included, the report not)."""


def _atomic_write(path: Path, text: str) -> None:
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


def _encode_row(row: Mapping[str, Any]) -> str:
    clean = {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()
    }
    return json.dumps(clean, default=_json_default, sort_keys=False)


def _decode_row(text: str) -> dict[str, Any]:
    row = json.loads(text)
    for k, v in row.items():
        if (v is None and k in METRICS) or (v is None and k.startswith("rt_")):
            row[k] = math.nan
    return row


def _prepare_dir(exp: Experiment, out_dir: Path, fresh: bool) -> dict[str, dict[str, Any]]:
    """Create or reopen the run directory; return the finished rows by trial id."""
    trials_dir = out_dir / "trials"
    marker = out_dir / "experiment.json"
    if fresh and trials_dir.exists():
        for f in trials_dir.glob("*.json"):
            f.unlink()
    if marker.exists() and not fresh:
        try:
            old = json.loads(marker.read_text("utf-8"))
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("digest") != exp.digest():
            raise UserError(
                f"experiment {exp.source}: the run directory {out_dir} holds trials of a "
                "different definition; give another --out or --fresh to start over"
            )
    trials_dir.mkdir(parents=True, exist_ok=True)
    _atomic_write(
        marker,
        json.dumps({"digest": exp.digest(), "definition": exp.canonical()}, indent=2, default=str),
    )
    done: dict[str, dict[str, Any]] = {}
    for f in sorted(trials_dir.glob("*.json")):
        try:
            row = _decode_row(f.read_text("utf-8"))
        except (OSError, json.JSONDecodeError):
            continue  # a file cut short by a crash: that trial runs again
        if row.get("status") == "ok":
            done[row["trial_id"]] = row
    return done


def _worker(args: tuple[Experiment, Trial, Callable[..., dict[str, Any]]]) -> dict[str, Any]:
    exp, trial, fn = args
    try:
        return fn(exp, trial)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failed trial is a row, not the end of the experiment
        return {
            "trial_id": trial.trial_id,
            "order": trial.order,
            "condition": trial.label,
            "condition_index": trial.condition_index,
            "rep": trial.rep,
            "seed": trial.seed,
            **{k: v for k, v in trial.condition.items()},
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}",
        }


def run_experiment(
    exp: Experiment,
    out_dir: str | Path | None = None,
    jobs: int | None = None,
    progress: bool = True,
    fresh: bool = False,
    trial_fn: Callable[[Experiment, Trial], dict[str, Any]] = run_trial,
    max_trials: int | None = None,
    stream: Any = None,
) -> ExperimentRun:
    """Run every trial not yet in `out_dir`, then write results, summary, report and plots.

    `jobs` worker processes (default: the machine's cores); `max_trials` stops after that many
    new trials (for a partial run; the rest run on the next call).
    """
    out = Path(out_dir) if out_dir is not None else Path("experiments") / exp.name
    check_scenarios(exp)
    done = _prepare_dir(exp, out, fresh)
    trials = exp.trials()
    todo = [t for t in trials if t.trial_id not in done]
    if max_trials is not None:
        todo = todo[:max_trials]
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    skipped = len(trials) - len([t for t in trials if t.trial_id not in done])
    bar = Progress(len(trials), skipped, stream, progress)
    ran = failed = 0
    stream = stream or sys.stderr
    if progress and done:
        stream.write(f"resuming: {len(done)} of {len(trials)} trials already done in {out}\n")

    def keep(row: dict[str, Any]) -> None:
        nonlocal ran, failed
        ok = row.get("status") == "ok"
        ran += 1
        failed += 0 if ok else 1
        _atomic_write(out / "trials" / f"{row['trial_id']}.json", _encode_row(row))
        if ok:
            done[row["trial_id"]] = row
        elif progress:
            stream.write(f"\ntrial {row['trial_id']} ({row['condition']}) failed: {row['error']}\n")
        bar.update(row.get("condition", ""), ok)

    t_start = time.perf_counter()
    if jobs == 1 or len(todo) <= 1:
        for t in todo:
            keep(_worker((exp, t, trial_fn)))
    else:
        import multiprocessing as mp

        # spawned workers (a fresh interpreter each: JSBSim and the JIT start clean); on Ctrl-C
        # the workers are terminated at once and only finished trials are kept
        ctx = mp.get_context("spawn")
        pool = ctx.Pool(min(jobs, len(todo)))
        try:
            for row in pool.imap_unordered(_worker, [(exp, t, trial_fn) for t in todo]):
                keep(row)
        except BaseException:
            pool.terminate()
            pool.join()
            raise
        pool.close()
        pool.join()
    trials_wall_s = time.perf_counter() - t_start
    rows = [
        done[t.trial_id]
        for t in sorted(trials, key=lambda t: (t.condition_index, t.rep))
        if t.trial_id in done
    ]
    write_results(out / "results.csv", rows)
    report_path, fig = write_report(exp, out, rows, total=len(trials))
    return ExperimentRun(out, rows, ran, skipped, failed, report_path, fig, trials_wall_s)


# --- results, statistics, report -----------------------------------------------------------


def write_results(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """One row per trial, CSV (pandas.read_csv reads it); NaN written as empty."""
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(
            {k: ("" if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()}
        )
    _atomic_write(path, buf.getvalue())


def _finite(values: Iterable[Any]) -> list[float]:
    out = []
    for v in values:
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, (int, float)) and math.isfinite(v):
            out.append(float(v))
    return out


def describe(values: Sequence[float]) -> dict[str, float]:
    """n, mean, sd (n-1) and the 95 % confidence interval of the mean (Student t)."""
    from scipy import stats

    xs = _finite(values)
    n = len(xs)
    if n == 0:
        return {"n": 0, "mean": math.nan, "sd": math.nan, "ci_lo": math.nan, "ci_hi": math.nan}
    mean = sum(xs) / n
    if n == 1:
        return {"n": 1, "mean": mean, "sd": math.nan, "ci_lo": math.nan, "ci_hi": math.nan}
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return {"n": n, "mean": mean, "sd": sd, "ci_lo": mean - half, "ci_hi": mean + half}


def effect_size(a: Sequence[float], b: Sequence[float]) -> dict[str, float]:
    """Cohen's d (pooled SD) and Hedges' g (small-sample corrected) of a against b, and Welch's p."""
    from scipy import stats

    xa, xb = _finite(a), _finite(b)
    na, nb = len(xa), len(xb)
    out = {
        "n_a": na,
        "n_b": nb,
        "diff": math.nan,
        "d": math.nan,
        "g": math.nan,
        "p_welch": math.nan,
    }
    if na < 2 or nb < 2:
        return out
    ma, mb = sum(xa) / na, sum(xb) / nb
    va = sum((x - ma) ** 2 for x in xa) / (na - 1)
    vb = sum((x - mb) ** 2 for x in xb) / (nb - 1)
    sp = math.sqrt(((na - 1) * va + (nb - 1) * vb) / (na + nb - 2))
    out["diff"] = ma - mb
    if sp > 0:
        d = (ma - mb) / sp
        j = 1.0 - 3.0 / (4.0 * (na + nb) - 9.0)
        out["d"], out["g"] = d, d * j
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # near-identical samples
            out["p_welch"] = float(stats.ttest_ind(xa, xb, equal_var=False).pvalue)
    return out


def _level_name(v: Any) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    return str(v)


def summarize(exp: Experiment, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per condition and metric: n, mean, sd, 95 % CI."""
    out = []
    by_cond: dict[int, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_cond.setdefault(int(r["condition_index"]), []).append(r)
    for ci, cond in enumerate(exp.conditions()):
        rs = by_cond.get(ci, [])
        for m in METRICS:
            s = describe([r.get(m) for r in rs])
            out.append({"condition": condition_label(cond), "metric": m, **s})
    return out


def effects(exp: Experiment, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The contrast factor's first level against its second, overall and within each stratum
    of the other factors."""
    f = exp.contrast
    la, lb = exp.factors[f][0], exp.factors[f][1]
    others = [k for k in exp.factors if k != f]
    strata: list[tuple[str, dict[str, Any] | None]] = [("all", None)]
    for combo in itertools.product(*[exp.factors[k] for k in others]):
        strata.append(
            (
                condition_label(dict(zip(others, combo, strict=True))),
                dict(zip(others, combo, strict=True)),
            )
        )
    if not others:
        strata = strata[:1]
    out = []
    for name, sel in strata:
        rs = [r for r in rows if sel is None or all(_same(r.get(k), v) for k, v in sel.items())]
        for m in METRICS:
            a = [r.get(m) for r in rs if _same(r.get(f), la)]
            b = [r.get(m) for r in rs if _same(r.get(f), lb)]
            e = effect_size(a, b)
            out.append(
                {
                    "stratum": name,
                    "metric": m,
                    "contrast": f"{f}={_level_name(la)} vs {f}={_level_name(lb)}",
                    **e,
                }
            )
    return out


def _same(a: Any, b: Any) -> bool:
    """A row's factor value equals a level (booleans are not numbers here)."""
    return isinstance(a, bool) == isinstance(b, bool) and a == b


def _fmt(v: Any, digits: int = 3) -> str:
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        if v != 0 and (abs(v) >= 1e4 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return (
            f"{v:.{digits}g}" if abs(v) < 1 else f"{v:.{max(digits, 1)}f}".rstrip("0").rstrip(".")
        )
    return str(v)


def report_markdown(
    exp: Experiment,
    rows: Sequence[Mapping[str, Any]],
    total: int,
    summary: Sequence[Mapping[str, Any]],
    eff: Sequence[Mapping[str, Any]],
    figure: str | None,
) -> str:
    conds = exp.conditions()
    n_ok = len(rows)
    signals = sorted({str(r.get("response_signal", "intent")) for r in rows}) or ["intent"]
    signal = " or ".join(
        "pilot's intended position" if x == "intent" else "lever position" for x in signals
    )
    lines = [
        f"# Experiment report: {exp.name}",
        "",
        exp.description.strip() or "",
        "",
        f"- definition: `{exp.source}` (digest {exp.digest()})",
        "- factors: "
        + "; ".join(
            f"{k} = {', '.join(_level_name(v) for v in vs)}" for k, vs in exp.factors.items()
        ),
        f"- conditions: {len(conds)}; repetitions: {exp.repetitions}; trials: {n_ok} of {total} completed",
        f"- seed: {exp.seed}; order: {exp.order}; scenario: {exp.scenario if isinstance(exp.scenario, str) else 'inline table'}",
        f"- response window {exp.metrics.response_window_s:g} s; response = the {signal} "
        f"{exp.metrics.response_drop_m * 1e3:g} mm aft of its peak since the cue's onset",
        "",
    ]
    if figure:
        lines += [f"![{exp.name}]({figure})", ""]
    lines = [ln for i, ln in enumerate(lines) if ln or (i and lines[i - 1])]
    lines += ["## Conditions", "", "| # | condition | trials |", "|---|---|---|"]
    counts: dict[int, int] = {}
    for r in rows:
        counts[int(r["condition_index"])] = counts.get(int(r["condition_index"]), 0) + 1
    for ci, c in enumerate(conds):
        lines.append(f"| {ci} | {condition_label(c)} | {counts.get(ci, 0)} |")
    lines += [
        "",
        "## Means and 95 % confidence intervals",
        "",
        "Mean [95 % CI of the mean, Student t] over the condition's trials.",
        "",
    ]
    labels = [condition_label(c) for c in conds]
    lines.append("| metric | " + " | ".join(labels) + " |")
    lines.append("|---" * (len(labels) + 1) + "|")
    by = {(s["condition"], s["metric"]): s for s in summary}
    for m in METRICS:
        cells = []
        for lab in labels:
            s = by[(lab, m)]
            if s["n"] == 0:
                cells.append("-")
            elif math.isfinite(s["ci_lo"]):
                cells.append(f"{_fmt(s['mean'])} [{_fmt(s['ci_lo'])}, {_fmt(s['ci_hi'])}]")
            else:
                cells.append(_fmt(s["mean"]))
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    if eff:
        lines += [
            "",
            f"## Effect sizes: {eff[0]['contrast']}",
            "",
            "Difference of means (first level minus second), Cohen's d with the pooled SD, "
            "Hedges' g (d times 1 - 3/(4(n_a + n_b) - 9)) and Welch's t-test p, for the key "
            "metrics; `effects.csv` has every metric.",
            "",
            "| stratum | metric | n | diff | d | g | p |",
            "|---|---|---|---|---|---|---|",
        ]
        for e in eff:
            if e["metric"] not in PLOT_METRICS or (e["n_a"] == 0 and e["n_b"] == 0):
                continue
            lines.append(
                f"| {e['stratum']} | {e['metric']} | {e['n_a']}+{e['n_b']} | {_fmt(e['diff'])} | "
                f"{_fmt(e['d'])} | {_fmt(e['g'])} | {_fmt(e['p_welch'])} |"
            )
    lines += ["", "## Metrics", ""]
    lines += [f"- `{m}`: {d}" for m, d in METRICS.items()]
    lines += [
        "",
        "One row per trial is in `results.csv`; `summary.csv` and `effects.csv` hold these tables.",
        "",
    ]
    return "\n".join(lines)


def _md_to_html(md: str, title: str) -> str:
    """A plain HTML rendering of the report's markdown (headings, lists, tables, images)."""
    out = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto}"
        "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:2px 6px}"
        "img{max-width:100%}</style></head><body>",
    ]
    in_table = in_list = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
                continue
            out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.startswith("- "):
            if not in_list:
                out.append("<ul>")
                in_list = True
            out.append(f"<li>{_inline(line[2:])}</li>")
            continue
        if in_list:
            out.append("</ul>")
            in_list = False
        m = re.match(r"!\[(.*)\]\((.*)\)", line)
        if m:
            out.append(f"<img alt='{html.escape(m.group(1))}' src='{html.escape(m.group(2))}'>")
        elif line.startswith("## "):
            out.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            out.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    if in_table:
        out.append("</table>")
    if in_list:
        out.append("</ul>")
    out.append("</body></html>")
    return "\n".join(out)


def _inline(s: str) -> str:
    return re.sub(r"`([^`]*)`", r"<code>\1</code>", html.escape(s))


def write_report(
    exp: Experiment, out: Path, rows: Sequence[Mapping[str, Any]], total: int
) -> tuple[Path, Path | None]:
    summary = summarize(exp, rows)
    eff = effects(exp, rows)
    _write_table(out / "summary.csv", summary)
    _write_table(out / "effects.csv", eff)
    fig = None
    if rows:
        try:
            fig = plot_overview(exp, rows, out / f"{exp.name}.png")
            plot_metrics(exp, rows, out / "plots")
        except ImportError:  # pragma: no cover - matplotlib is a dependency
            fig = None
    md = report_markdown(exp, rows, total, summary, eff, fig.name if fig else None)
    path = out / "report.md"
    _atomic_write(path, md)
    _atomic_write(out / "report.html", _md_to_html(md, f"Experiment {exp.name}"))
    return path, fig


def _write_table(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    write_results(path, rows)


# --- plots ---------------------------------------------------------------------------------


def _groups(exp: Experiment) -> tuple[str, list[Any], list[dict[str, Any]]]:
    """The contrast factor (colours) and the other factors' combinations (x positions)."""
    f = exp.contrast
    others = [k for k in exp.factors if k != f]
    xs = [
        dict(zip(others, c, strict=True))
        for c in itertools.product(*[exp.factors[k] for k in others])
    ]
    return f, list(exp.factors[f]), xs or [{}]


def _panel(ax: Any, exp: Experiment, rows: Sequence[Mapping[str, Any]], metric: str) -> None:
    f, levels, xs = _groups(exp)
    width = 0.8 / len(levels)
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
    rng = random.Random(0)
    for li, lev in enumerate(levels):
        means, los, his, pos = [], [], [], []
        for xi, sel in enumerate(xs):
            vals = [
                r.get(metric)
                for r in rows
                if _same(r.get(f), lev) and all(_same(r.get(k), v) for k, v in sel.items())
            ]
            s = describe(vals)
            x = xi + (li - (len(levels) - 1) / 2) * width
            pos.append(x)
            means.append(s["mean"])
            lo = s["mean"] - s["ci_lo"] if math.isfinite(s["ci_lo"]) else 0.0
            hi = s["ci_hi"] - s["mean"] if math.isfinite(s["ci_hi"]) else 0.0
            los.append(lo)
            his.append(hi)
            pts = _finite(vals)
            ax.scatter(
                [x + width * 0.25 + rng.random() * width * 0.2 for _ in pts],
                pts,
                s=10,
                color=colors[li % len(colors)],
                alpha=0.45,
                zorder=3,
            )
        ax.errorbar(
            pos,
            means,
            yerr=[los, his],
            fmt="o",
            markersize=7,
            capsize=4,
            elinewidth=1.5,
            color=colors[li % len(colors)],
            label=f"{f}={_level_name(lev)}",
            zorder=4,
        )
    ax.set_xlim(-0.6, len(xs) - 0.4)
    ax.set_xticks(range(len(xs)))
    ax.set_xticklabels([condition_label(s) if s else "all" for s in xs], fontsize=8)
    ax.set_title(METRICS.get(metric, metric), fontsize=9)
    ax.grid(axis="y", alpha=0.3)


def plot_overview(exp: Experiment, rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """The report's figure: the key metrics per condition, mean with 95 % CI and every trial."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    for ax, m in zip(axes.flat, PLOT_METRICS, strict=True):
        _panel(ax, exp, rows, m)
    axes.flat[0].legend(fontsize=8)
    n = len(rows)
    fig.suptitle(
        f"{exp.name}: {len(exp.conditions())} conditions, {n} trials "
        "(large marker: mean with its 95 % CI, small dots: the trials)",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_metrics(exp: Experiment, rows: Sequence[Mapping[str, Any]], folder: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for m in METRICS:
        fig, ax = plt.subplots(figsize=(6, 4))
        _panel(ax, exp, rows, m)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = folder / f"{m}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        out.append(p)
    return out
