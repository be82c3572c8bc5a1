"""An experiment's definition: factors, conditions, trials and their seeds, metric parameters,
checked and loaded from TOML (docs/experiments.md lists every field).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import random
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from cosim.contracts.errors import ParameterError, UserError
from cosim.experiments.workload_pilot import WorkloadPilotParams, pilot_param_names
from lever.cues import CueParams

HANDS = ("a", "b", "c")
FACTOR_KINDS = ("cues", "hand", "patterns", "scenario", "failure_time_s")
"""Factors by name; pilot parameters are factors named `pilot.<channel>.<parameter>`."""

METRICS: dict[str, str] = {
    "time_beyond_powera_s": "time with the demand beyond the power available (s)",
    "energy_beyond_powera_kJ": "energy demanded beyond the power available (kJ)",
    "cues_total": "cue episodes (wanted demand beyond powera; battery low while assisting the ICE)",
    "cues_missed": "cue episodes not noticed (from percepts) within the window",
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
    "effort_N_s",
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
    measures: Mapping[str, Callable[..., float]] = field(default_factory=dict)
    """Custom measures (Python only): column name -> a module-level function of the trial's
    messages (`cosim.experiments.percept_trial.TrialMessages`) returning a number."""
    record_trials: bool = False
    """Write an MCAP recording of every trial (`recordings/ID.mcap` in the run directory)."""
    source: str = "<python>"
    base_dir: str = "."

    def __post_init__(self) -> None:
        _validate(self)
        _validate_measures(self)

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
            "measures": {
                k: f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', repr(f))}"
                for k, f in sorted(self.measures.items())
            },
            "record_trials": self.record_trials,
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
        _validate_factor(e, name, levels, known_pilot)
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
    for pname, overrides in e.patterns.items():
        try:
            CueParams(**dict(overrides))
        except TypeError as exc:
            known = ", ".join(f.name for f in dataclasses.fields(CueParams))
            raise _fail(src, f"patterns.{pname}", f"{exc} (known: {known})") from None
        except ParameterError as exc:
            raise _fail(src, f"patterns.{pname}", str(exc)) from None


def _validate_factor(e: Experiment, name: str, levels: Any, known_pilot: set[str]) -> None:
    """One factor's levels, checked by its kind."""
    src = e.source
    where = f"factors.{name}"
    if not isinstance(levels, (list, tuple)) or not levels:
        raise _fail(e.source, where, "must be a non-empty array of levels")
    if len({json.dumps(v, sort_keys=True, default=str) for v in levels}) != len(levels):
        raise _fail(e.source, where, f"repeated level in {list(levels)!r}")
    if name == "cues":
        bad = [v for v in levels if not isinstance(v, bool)]
        if bad:
            raise _fail(e.source, where, f"{bad[0]!r}: levels must be true or false")
    elif name == "hand":
        bad = [v for v in levels if v not in HANDS]
        if bad:
            raise _fail(e.source, where, f"{bad[0]!r} is not a hand set (a, b, c)")
    elif name == "patterns":
        bad = [v for v in levels if v != "default" and v not in e.patterns]
        if bad:
            have = ", ".join(["default", *e.patterns])
            raise _fail(e.source, where, f"{bad[0]!r} is not a pattern set (defined: {have})")
    elif name == "scenario":
        bad = [v for v in levels if not isinstance(v, (str, Mapping))]
        if bad:
            raise _fail(e.source, where, f"{bad[0]!r}: levels must be scenario names or paths")
    elif name == "failure_time_s":
        bad = [
            v
            for v in levels
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0
        ]
        if bad:
            raise _fail(e.source, where, f"{bad[0]!r}: levels must be times in s >= 0")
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
                raise _fail(e.source, where, str(exc)) from None
    else:
        kinds = ", ".join([*FACTOR_KINDS, "pilot.<channel>.<parameter>"])
        raise _fail(e.source, where, f"unknown factor (known: {kinds})")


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
    "record_trials",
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
        record_trials=data.get("record_trials", False),
        source=source,
        base_dir=base_dir,
    )


def _validate_measures(e: Experiment) -> None:
    if not isinstance(e.record_trials, bool):
        raise _fail(e.source, "record_trials", f"{e.record_trials!r}: must be true or false")
    if not isinstance(e.measures, Mapping):
        raise _fail(e.source, "measures", "must be a mapping of column name -> function")
    for name, fn in e.measures.items():
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
            raise _fail(e.source, f"measures.{name}", "the name must be an identifier")
        if name in METRICS or name in e.factors:
            raise _fail(e.source, f"measures.{name}", "clashes with a metric or a factor")
        if not callable(fn):
            raise _fail(e.source, f"measures.{name}", f"{fn!r} is not a function")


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
