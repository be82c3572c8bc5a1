"""Fit the cell's R0, RC pair and resistance factors to the committed PyBaMM reference curves.

    python scripts/fit_battery_ecm.py

Least squares (scipy) of the production `powertrain.battery.Battery`, run as one isothermal
cell, against `powertrain/data/pybamm_lgm50_chen2020.json` (see scripts/pybamm_reference.py):

1. R0, R1, tau1 at 50 % SoC and the SoC factor table at SoC 0.1-0.9 (the 50 % factor held at
   1), on the nine 25 degC DFN pulses (every sample after the current step) and the 25 degC
   1C DFN discharge over SoC 0.1-0.9, every residual in volts with equal weight;
2. the Arrhenius temperature E_a / R, on the 10 and 40 degC pulses with the rest held.

It prints the values to carry into `powertrain/params.py` (BatteryParams); it writes nothing.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from powertrain.params import BatteryParams
from powertrain.validation import (
    cell_params,
    reference,
    simulate_current,
)

SOCS = (0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9)


def params_of(x: np.ndarray, arr_K: float = 0.0) -> BatteryParams:
    r0, r1, tau, *f = (float(v) for v in x)
    table = dict(zip(SOCS, f, strict=True))
    table[0.5] = 1.0
    inner = [table[round(0.1 * k, 1)] for k in range(1, 10)]
    factor = (inner[0], *inner, inner[-1])
    return dataclasses.replace(
        BatteryParams(),
        r0_cell_ohm=r0,
        r1_cell_ohm=r1,
        tau1_s=tau,
        resistance_soc_factor=factor,
        resistance_activation_K=arr_K,
    )


def pulse_residuals(p: BatteryParams, pulses: list[dict]) -> list[np.ndarray]:
    out = []
    for pulse in pulses:
        t = pulse["t_s"][1:]
        v = simulate_current(
            cell_params(p, pulse["temp_K"]), pulse["soc_norm"], pulse["current_A"], t, 0.1
        )
        out.append(np.array(v) - np.array(pulse["voltage_V"][1:]))
    return out


def main() -> int:
    ref = reference()
    pulses25 = [p for p in ref["pulses"] if abs(p["temp_K"] - 298.15) < 0.01]
    pulses_t = [p for p in ref["pulses"] if abs(p["temp_K"] - 298.15) >= 0.01]
    dfn = next(r for r in ref["discharge_1C"] if r["model"] == "DFN")
    q_Ah = BatteryParams().cell_capacity_Ah
    keep = [0.1 <= 1.0 - c / q_Ah <= 0.9 for c in dfn["capacity_Ah"]]

    def resid(x: np.ndarray) -> np.ndarray:
        p = params_of(x)
        parts = pulse_residuals(p, pulses25)
        v = simulate_current(cell_params(p), 1.0, dfn["current_A"], dfn["t_s"], 1.0)
        d = np.array(v) - np.array(dfn["voltage_V"])
        parts.append(d[np.array(keep)])
        return np.concatenate(parts)

    x0 = np.array([0.023, 0.01, 30.0] + [1.0] * len(SOCS))
    lo = np.array([1e-4, 1e-4, 1.0] + [0.3] * len(SOCS))
    hi = np.array([0.1, 0.1, 1000.0] + [3.0] * len(SOCS))
    fit = least_squares(resid, x0, bounds=(lo, hi), x_scale="jac")
    x = fit.x

    def resid_t(a: np.ndarray) -> np.ndarray:
        return np.concatenate(pulse_residuals(params_of(x, float(a[0])), pulses_t))

    fit_t = least_squares(resid_t, np.array([1000.0]), bounds=([0.0], [20000.0]))
    p = params_of(x, float(fit_t.x[0]))
    print(f"r0_cell_ohm = {p.r0_cell_ohm:.5f}")
    print(f"r1_cell_ohm = {p.r1_cell_ohm:.5f}")
    print(f"tau1_s = {p.tau1_s:.2f}")
    print(
        "resistance_soc_factor = (" + ", ".join(f"{v:.3f}" for v in p.resistance_soc_factor) + ")"
    )
    print(f"resistance_activation_K = {p.resistance_activation_K:.0f}")
    print(f"rms residual 25 degC: {1e3 * np.sqrt(np.mean(fit.fun**2)):.2f} mV")
    print(f"rms residual 10/40 degC pulses: {1e3 * np.sqrt(np.mean(fit_t.fun**2)):.2f} mV")
    return 0


if __name__ == "__main__":
    sys.exit(main())
