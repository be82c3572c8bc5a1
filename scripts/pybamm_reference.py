"""Regenerate the PyBaMM reference curves of the LG M50 cell (Chen2020 parameter set).

Run with PyBaMM installed (the optional extra: `pip install -e '.[battery]'`):

    python scripts/pybamm_reference.py [--out powertrain/data/pybamm_lgm50_chen2020.json]

It writes one JSON file with, for the cell as PyBaMM's `Chen2020` parameter set describes it
(Chen et al. 2020, J. Electrochem. Soc. 167 080534):

- `stoichiometry`: the charge-balanced electrode stoichiometry limits PyBaMM solves
  (`get_min_max_stoichiometries`) and the capacity each electrode holds between them;
- `ocv`: the full-cell OCV U_p(y) - U_n(x) at 101 SoC points, from PyBaMM's own electrode OCP
  functions evaluated at those limits, and the energy it stores;
- `discharge_1C`: constant-current 1C (5 A) discharges from 100 % SoC to 2.5 V, DFN and SPMe,
  isothermal at 25 degC, the terminal voltage every 10 s;
- `pulses`: 30 s, 5 A discharge pulses after a rest, DFN, at SoC 0.1..0.9 (25 degC) and at
  50 % SoC at 10 and 40 degC, the terminal voltage every 0.1 s.

The file records this script's name, the PyBaMM version and the parameter set. The project
never imports PyBaMM at run time: `powertrain/validation.py` and the tests read this file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

PARAMETER_SET = "Chen2020"
CELL_CURRENT_1C_A = 5.0
PULSE_SOCS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
PULSE_TEMPS_K = (283.15, 298.15, 313.15)
PULSE_S = 30.0
REST_S = 10.0


def _params(pybamm, temp_K: float):
    pv = pybamm.ParameterValues(PARAMETER_SET)
    pv["Ambient temperature [K]"] = temp_K
    pv["Initial temperature [K]"] = temp_K
    return pv


def _round(values, digits: int = 6) -> list[float]:
    return [round(float(v), digits) for v in values]


def stoichiometry(pybamm) -> dict:
    pv = _params(pybamm, 298.15)
    x0, x100, y100, y0 = (float(v) for v in pybamm.lithium_ion.get_min_max_stoichiometries(pv))
    f = 96485.33212
    area = pv["Electrode height [m]"] * pv["Electrode width [m]"]

    def capacity_Ah(side: str, lo: float, hi: float) -> float:
        c_max = pv[f"Maximum concentration in {side} electrode [mol.m-3]"]
        eps = pv[f"{side.capitalize()} electrode active material volume fraction"]
        length = pv[f"{side.capitalize()} electrode thickness [m]"]
        return f * c_max * eps * length * area * (hi - lo) / 3600.0

    return {
        "x_soc0": x0,
        "x_soc100": x100,
        "y_soc0": y0,
        "y_soc100": y100,
        "negative_capacity_Ah": capacity_Ah("negative", x0, x100),
        "positive_capacity_Ah": capacity_Ah("positive", y100, y0),
    }


def ocv(pybamm, st: dict) -> dict:
    pv = _params(pybamm, 298.15)
    up = pv["Positive electrode OCP [V]"]
    un = pv["Negative electrode OCP [V]"]
    soc = [i / 100 for i in range(101)]
    volts = []
    for s in soc:
        x = st["x_soc0"] + (st["x_soc100"] - st["x_soc0"]) * s
        y = st["y_soc0"] + (st["y_soc100"] - st["y_soc0"]) * s
        v = pv.evaluate(up(pybamm.Scalar(y))) - pv.evaluate(un(pybamm.Scalar(x)))
        volts.append(float(v))
    # stored energy: the OCV integral over the capacity (fine trapezoid on a 2001-point grid)
    n = 2000
    acc = 0.0
    prev = None
    for i in range(n + 1):
        s = i / n
        x = st["x_soc0"] + (st["x_soc100"] - st["x_soc0"]) * s
        y = st["y_soc0"] + (st["y_soc100"] - st["y_soc0"]) * s
        v = float(pv.evaluate(up(pybamm.Scalar(y))) - pv.evaluate(un(pybamm.Scalar(x))))
        if prev is not None:
            acc += 0.5 * (prev + v) / n
        prev = v
    cap = 0.5 * (st["negative_capacity_Ah"] + st["positive_capacity_Ah"])
    return {"soc_norm": soc, "ocv_V": _round(volts), "energy_Wh": acc * cap}


def discharge(pybamm, model_name: str) -> dict:
    model = getattr(pybamm.lithium_ion, model_name)()
    exp = pybamm.Experiment([f"Discharge at {CELL_CURRENT_1C_A} A until 2.5 V (10 second period)"])
    sim = pybamm.Simulation(model, parameter_values=_params(pybamm, 298.15), experiment=exp)
    sol = sim.solve(initial_soc=1.0)
    t = sol["Time [s]"].entries
    return {
        "model": model_name,
        "temp_K": 298.15,
        "current_A": CELL_CURRENT_1C_A,
        "t_s": _round(t, 3),
        "capacity_Ah": _round(sol["Discharge capacity [A.h]"].entries),
        "voltage_V": _round(sol["Voltage [V]"].entries),
    }


def pulse(pybamm, soc: float, temp_K: float) -> dict:
    model = pybamm.lithium_ion.DFN()
    exp = pybamm.Experiment(
        [
            f"Rest for {REST_S} seconds (1 second period)",
            f"Discharge at {CELL_CURRENT_1C_A} A for {PULSE_S} seconds (0.1 second period)",
        ]
    )
    sim = pybamm.Simulation(model, parameter_values=_params(pybamm, temp_K), experiment=exp)
    sol = sim.solve(initial_soc=soc)
    rest = sol.cycles[0].steps[0]
    step = sol.cycles[1].steps[0]
    t0 = float(step["Time [s]"].entries[0])
    return {
        "model": "DFN",
        "soc_norm": soc,
        "temp_K": temp_K,
        "current_A": CELL_CURRENT_1C_A,
        "rest_voltage_V": round(float(rest["Voltage [V]"].entries[-1]), 6),
        "t_s": _round(step["Time [s]"].entries - t0, 3),
        "voltage_V": _round(step["Voltage [V]"].entries),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).resolve().parents[1] / "powertrain/data/pybamm_lgm50_chen2020.json",
    )
    args = ap.parse_args(argv)
    try:
        import pybamm
    except ImportError:
        print("pybamm_reference: PyBaMM is not installed (pip install pybamm)", file=sys.stderr)
        return 2
    pybamm.set_logging_level("ERROR")
    st = stoichiometry(pybamm)
    data = {
        "generated_by": "scripts/pybamm_reference.py",
        "pybamm_version": pybamm.__version__,
        "parameter_set": PARAMETER_SET,
        "cell": "LG M50 (INR21700-M50), Chen et al. 2020, J. Electrochem. Soc. 167 080534",
        "stoichiometry": st,
        "ocv": ocv(pybamm, st),
        "discharge_1C": [discharge(pybamm, "DFN"), discharge(pybamm, "SPMe")],
        "pulses": [pulse(pybamm, s, 298.15) for s in PULSE_SOCS]
        + [pulse(pybamm, 0.5, t) for t in PULSE_TEMPS_K if t != 298.15],
    }
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out.name}: PyBaMM {pybamm.__version__}, {PARAMETER_SET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
