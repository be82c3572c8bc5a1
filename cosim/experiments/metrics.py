"""The metrics of a trial, measured by an observer at every exchange step (`TrialMeter`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from cosim.experiments.definition import MetricParams
from lever.mapping import PowerLeverMap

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
