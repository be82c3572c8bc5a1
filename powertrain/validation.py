"""The powertrain's figures beside independent references: PyBaMM for the cell, datasheets and
published figures for the pack, engine and motor. `cosim validate` prints them.

The cell is run through the production `Battery` as a one-cell pack (isothermal: a thermal
mass so large the temperature stays where PyBaMM's isothermal runs hold it), under the same
currents as the PyBaMM reference curves in `data/pybamm_lgm50_chen2020.json` (written by
`scripts/pybamm_reference.py`; PyBaMM itself is never imported here).

Each figure is a `Figure`: what, the model's value, the reference value and where it comes
from, the error and the bound it is held to (None: reported, not bounded).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from importlib import resources
from typing import Any

from powertrain.battery import Battery, cell_energy_V, cell_ocv_V
from powertrain.params import BatteryParams, IceParams, MotorParams, PowertrainParams

REFERENCE_FILE = "pybamm_lgm50_chen2020.json"


@dataclass(frozen=True, slots=True)
class Figure:
    group: str
    name: str
    model: float
    reference: float | None
    unit: str
    source: str
    error: float | None = None
    """model - reference (or a stated error measure, e.g. an rms), in `error_unit`."""
    error_unit: str = ""
    bound: float | None = None
    """|error| must stay within this (None: reported only)."""
    low: float | None = None
    high: float | None = None
    """A band the model's figure must fall in (None: no such bound)."""

    @property
    def ok(self) -> bool:
        if self.bound is not None and not (
            self.error is not None and abs(self.error) <= self.bound
        ):
            return False
        if self.low is not None and not self.model >= self.low:
            return False
        return self.high is None or self.model <= self.high

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["ok"] = self.ok
        return d


def reference() -> dict[str, Any]:
    """The committed PyBaMM reference curves."""
    text = resources.files("powertrain").joinpath("data", REFERENCE_FILE).read_text()
    return json.loads(text)


def cell_params(base: BatteryParams | None = None, temp_K: float = 298.15) -> BatteryParams:
    """`base` (default BatteryParams()) as one isothermal cell at `temp_K`, no pack limits."""
    b = base if base is not None else BatteryParams()
    return dataclasses.replace(
        b,
        cells_series=1,
        cells_parallel=1,
        strings=1,
        p_discharge_max_W=1e9,
        p_charge_max_W=1e9,
        i_discharge_max_cell_A=1e3,
        i_discharge_cont_cell_A=1e3,
        i_charge_max_cell_A=1e3,
        soc_min_norm=0.0,
        soc_empty_norm=0.0,
        cell_cp_J_kgK=1e12,  # isothermal, as PyBaMM's runs
        cooling_W_K=0.0,
        ambient_K=temp_K,
    )


def simulate_current(
    p: BatteryParams, soc0_norm: float, current_A: float, times_s: list[float], dt_s: float
) -> list[float]:
    """Terminal voltage of the `Battery` under a constant current at each time (the mean of
    the step ending there; the first time, 0, reads the OCV)."""
    bat = Battery(p, soc0_norm)
    out: list[float] = []
    t = 0.0
    for target in times_s:
        while t < target - 1e-9:
            h = min(dt_s, target - t)
            bat.limits(h)
            bat.step(bat.power_for_current_W(current_A), h)
            t += h
        out.append(bat.voltage_V if t > 0.0 else cell_ocv_V(soc0_norm))
    return out


def _rms(xs: list[float]) -> float:
    return math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else math.nan


def discharge_error_V(p: BatteryParams, run: dict[str, Any]) -> tuple[float, float]:
    """rms and max |ECM - PyBaMM| over 10-90 % SoC of a 1C discharge from full (V)."""
    q_Ah = p.cell_capacity_Ah
    t = run["t_s"]
    v_model = simulate_current(cell_params(p, run["temp_K"]), 1.0, run["current_A"], t, 1.0)
    err = [
        vm - vr
        for vm, vr, c in zip(v_model, run["voltage_V"], run["capacity_Ah"], strict=True)
        if 0.1 <= 1.0 - c / q_Ah <= 0.9
    ]
    return _rms(err), max(abs(e) for e in err)


def pulse_resistance_ohm(pulse: dict[str, Any], at_s: float, p: BatteryParams | None) -> float:
    """(rest voltage - voltage at `at_s` into the pulse) / current: of the reference (p None)
    or of the ECM `p` under the same pulse."""
    t = pulse["t_s"]
    i = min(range(len(t)), key=lambda k: abs(t[k] - at_s))
    if p is None:
        return (pulse["rest_voltage_V"] - pulse["voltage_V"][i]) / pulse["current_A"]
    cp = cell_params(p, pulse["temp_K"])
    v = simulate_current(cp, pulse["soc_norm"], pulse["current_A"], [t[i]], 0.1)[0]
    return (cell_ocv_V(pulse["soc_norm"]) - v) / pulse["current_A"]


def cell_figures(p: BatteryParams | None = None) -> list[Figure]:
    p = p if p is not None else BatteryParams()
    ref = reference()
    src = f"PyBaMM {ref['pybamm_version']} {ref['parameter_set']}"
    figs: list[Figure] = []
    oc = ref["ocv"]
    err = [cell_ocv_V(s) - v for s, v in zip(oc["soc_norm"], oc["ocv_V"], strict=True)]
    inner = [e for s, e in zip(oc["soc_norm"], err, strict=True) if 0.1 <= s <= 0.9]
    figs.append(
        Figure("cell", "OCV, rms over SoC 0-1", _rms(err) * 1e3, 0.0, "mV", src + " OCV",
               _rms(err) * 1e3, "mV", 5.0)
    )  # fmt: skip
    figs.append(
        Figure("cell", "OCV, max over SoC 0.1-0.9", max(abs(e) for e in inner) * 1e3, 0.0, "mV",
               src + " OCV", max(abs(e) for e in inner) * 1e3, "mV", None)
    )  # fmt: skip
    st = ref["stoichiometry"]
    cap_ref = 0.5 * (st["negative_capacity_Ah"] + st["positive_capacity_Ah"])
    figs.append(
        Figure("cell", "capacity SoC 0-1", p.cell_capacity_Ah, cap_ref, "Ah",
               src + " balanced stoichiometry", p.cell_capacity_Ah - cap_ref, "Ah", 0.01)
    )  # fmt: skip
    e_model = cell_energy_V(1.0) * p.cell_capacity_Ah
    figs.append(
        Figure("cell", "stored energy SoC 0-1", e_model, oc["energy_Wh"], "Wh", src + " OCV integral",
               e_model - oc["energy_Wh"], "Wh", 0.1)
    )  # fmt: skip
    for run in ref["discharge_1C"]:
        rms, mx = discharge_error_V(p, run)
        figs.append(
            Figure("cell", f"1C discharge vs {run['model']}, rms over SoC 0.1-0.9", rms * 1e3,
                   0.0, "mV", f"{src} {run['model']} 25 degC", rms * 1e3, "mV", 20.0)
        )  # fmt: skip
        figs.append(
            Figure("cell", f"1C discharge vs {run['model']}, max over SoC 0.1-0.9", mx * 1e3,
                   0.0, "mV", f"{src} {run['model']} 25 degC", mx * 1e3, "mV", None)
        )  # fmt: skip
    for pulse in ref["pulses"]:
        soc, temp = pulse["soc_norm"], pulse["temp_K"]
        main = soc == 0.5
        for at in (0.1, 10.0, 30.0):
            if not main and at != 10.0:
                continue
            r_ref = pulse_resistance_ohm(pulse, at, None)
            r_mod = pulse_resistance_ohm(pulse, at, p)
            bound = 10.0 if (main and at == 10.0 and abs(temp - 298.15) < 0.01) else None
            figs.append(
                Figure("cell", f"1C pulse resistance at {at:g} s, SoC {soc:.1f}, "
                       f"{temp - 273.15:.0f} degC", r_mod * 1e3, r_ref * 1e3, "mOhm",
                       f"{src} DFN", 100.0 * (r_mod / r_ref - 1.0), "%", bound)
            )  # fmt: skip
    return figs


def rating_figures(params: PowertrainParams | None = None) -> list[Figure]:
    """Ratings the model holds, beside their sources (the figures the limits are built from)."""
    pp = params if params is not None else PowertrainParams()
    b: BatteryParams = pp.battery
    ice: IceParams = pp.ice
    m: MotorParams = pp.motor
    n_p = b.cells_parallel * b.strings
    from powertrain.battery import Battery, cell_energy_V

    pack_kWh = cell_energy_V(1.0) * b.cell_capacity_Ah * b.cells / 1e3
    bat = Battery(b, 0.5)
    bat.limits(0.01)
    dis_half_W = bat.dis_max_W
    bat = Battery(b, 0.3)
    bat.limits(0.01)
    dis_low_W = bat.dis_max_W
    figs = [
        Figure("pack", "continuous discharge current", b.i_discharge_cont_cell_A * n_p,
               7.28 * n_p, "A", "LG M50 datasheet 7.28 A a cell x cells in parallel", None),
        Figure("pack", "maximum charge current", b.i_charge_max_cell_A * n_p, 3.395 * n_p, "A",
               "LG M50 datasheet 3.395 A a cell x cells in parallel", None),
        Figure("pack", "cells", b.cells, None, "",
               "180s x 2 strings assumed; 12p sized from the cell's ratings (docs/powertrain.md)"),
        Figure("pack", "cells' mass", b.cells * b.cell_mass_kg, None, "kg",
               "LG M50 datasheet 69 g a cell (modules, BMS and cooling not included)"),
        Figure("pack", "stored energy (OCV integral, SoC 0-1)", pack_kWh, None, "kWh",
               "Chen2020 OCV x capacity x cells"),
        Figure("pack", "discharge power at SoC 0.5 within 1.45 C", dis_half_W / 1e3,
               b.p_discharge_max_W / 1e3, "kW",
               "the battery's share of the 200 kW take-off (p_discharge_max_W): the sizing rule",
               dis_half_W / 1e3 - b.p_discharge_max_W / 1e3, "kW", None,
               b.p_discharge_max_W / 1e3 * (1 - 1e-9)),
        Figure("pack", "discharge power at SoC 0.3 within 1.45 C", dis_low_W / 1e3, None, "kW",
               "the model at the 'low' threshold"),
        Figure("engine", "take-off power (5 min)", ice.rated_W / 1e3, 104.0, "kW",
               "Rotax 915 iS operator's manual, 141 hp (rounded up to drive the generator)",
               ice.rated_W / 1e3 - 104.0, "kW", 2.0),
        Figure("engine", "maximum continuous power", ice.continuous_W / 1e3, 100.7, "kW",
               "Rotax 915 iS operator's manual, 135 hp", ice.continuous_W / 1e3 - 100.7, "kW",
               0.5),
        Figure("engine", "generator DC power, continuous", ice.electrical_continuous_W / 1e3,
               None, "kW", "continuous brake power x generator efficiency 0.95 (assumption)"),
        Figure("motor", "take-off power", m.takeoff_W / 1e3, 200.0, "kW",
               "HYPSTAIR press release 2016-02-09", m.takeoff_W / 1e3 - 200.0, "kW", 0.0),
        Figure("motor", "continuous power", m.continuous_W / 1e3, 150.0, "kW",
               "HYPSTAIR press release 2016-02-09", m.continuous_W / 1e3 - 150.0, "kW", 0.0),
    ]  # fmt: skip
    figs += motor_figures(m)
    return figs


P0_RANGE_W = (1000.0, 3000.0)
"""The no-load loss P0 is known only to within ~1-3 kW (a 200 kW drive's iron, friction and
inverter switching losses at governed speed; assumption): the efficiencies are reported over it."""


def motor_figures(m: MotorParams) -> list[Figure]:
    """Motor + inverter efficiency from the loss law (`powertrain/motor.py`), at the model's P0
    and over P0's 1-3 kW range."""
    from powertrain.motor import dc_from_shaft_W

    out = []
    for shaft_kW in (10.0, 50.0, 150.0, 200.0):
        eta = 100.0 * shaft_kW * 1e3 / dc_from_shaft_W(shaft_kW * 1e3, m)
        lo, hi = (
            100.0
            * shaft_kW
            * 1e3
            / dc_from_shaft_W(shaft_kW * 1e3, dataclasses.replace(m, loss_p0_W=p0))
            for p0 in (P0_RANGE_W[1], P0_RANGE_W[0])
        )
        out.append(
            Figure("motor", f"motor+inverter efficiency at {shaft_kW:g} kW", eta, None, "%",
                   f"loss law P0 + k1 P + k2 P^2 (Larminie & Lowry's loss model; coefficients "
                   f"assumed), P0 {m.loss_p0_W / 1e3:g} kW; over P0 1-3 kW: {lo:.1f}-{hi:.1f} %")
        )  # fmt: skip
    return out


def figures(params: PowertrainParams | None = None) -> list[Figure]:
    pp = params if params is not None else PowertrainParams()
    return cell_figures(pp.battery) + rating_figures(pp)
