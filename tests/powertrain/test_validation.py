"""The cell against the committed PyBaMM reference (Chen2020): OCV within 5 mV rms, the 1C
discharge within 20 mV rms of the DFN over 10-90 % SoC, the 10 s pulse resistance within 10 %
at 25 degC and 50 % SoC; the reference file says what made it; `cosim validate` prints every
figure with its reference and error and exits 0, and rejects an unknown group in one line."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from powertrain.battery import cell_ocv_V
from powertrain.params import BatteryParams
from powertrain.validation import (
    cell_figures,
    discharge_error_V,
    pulse_resistance_ohm,
    reference,
)

REF = reference()


def test_reference_records_its_origin():
    assert REF["generated_by"] == "scripts/pybamm_reference.py"
    assert REF["parameter_set"] == "Chen2020"
    assert REF["pybamm_version"].count(".") >= 2
    models = {r["model"] for r in REF["discharge_1C"]}
    assert models == {"DFN", "SPMe"}


def test_stoichiometry_is_charge_consistent():
    st = REF["stoichiometry"]
    assert st["negative_capacity_Ah"] == pytest.approx(st["positive_capacity_Ah"], rel=1e-6)
    assert BatteryParams().cell_capacity_Ah == pytest.approx(st["negative_capacity_Ah"], abs=1e-3)


def test_ocv_within_5_mV_rms_of_pybamm():
    oc = REF["ocv"]
    err = [cell_ocv_V(s) - v for s, v in zip(oc["soc_norm"], oc["ocv_V"], strict=True)]
    assert math.sqrt(sum(e * e for e in err) / len(err)) < 5e-3
    assert max(abs(e) for e in err) < 5e-3


@pytest.mark.parametrize("model", ["DFN", "SPMe"])
def test_1c_discharge_within_20_mV_rms(model):
    run = next(r for r in REF["discharge_1C"] if r["model"] == model)
    rms, _ = discharge_error_V(BatteryParams(), run)
    assert rms < 20e-3


def test_10_s_pulse_resistance_within_10_percent_at_25C_half_charge():
    pulse = next(
        p for p in REF["pulses"] if p["soc_norm"] == 0.5 and abs(p["temp_K"] - 298.15) < 0.01
    )
    r_ref = pulse_resistance_ohm(pulse, 10.0, None)
    r_mod = pulse_resistance_ohm(pulse, 10.0, BatteryParams())
    assert 0.020 < r_ref < 0.040  # PyBaMM's DFN: ~28.7 mOhm
    assert abs(r_mod / r_ref - 1.0) < 0.10


def test_the_old_impedance_fails_the_same_check():
    """The ablation: the previous 10 + 6 mOhm cell is far from PyBaMM (so the check can fail)."""
    old = BatteryParams(
        r0_cell_ohm=0.010,
        r1_cell_ohm=0.006,
        tau1_s=20.0,
        resistance_soc_factor=(1.0, 1.0),
        resistance_activation_K=0.0,
    )
    pulse = next(
        p for p in REF["pulses"] if p["soc_norm"] == 0.5 and abs(p["temp_K"] - 298.15) < 0.01
    )
    assert pulse_resistance_ohm(pulse, 10.0, old) < 0.6 * pulse_resistance_ohm(pulse, 10.0, None)
    run = next(r for r in REF["discharge_1C"] if r["model"] == "DFN")
    assert discharge_error_V(old, run)[0] > 0.05


def test_temperature_dependence_follows_pybamm():
    """Pulses at 10 and 40 degC: the model's 10 s resistance within 10 % of PyBaMM's."""
    for pulse in REF["pulses"]:
        if pulse["soc_norm"] != 0.5:
            continue
        r_ref = pulse_resistance_ohm(pulse, 10.0, None)
        r_mod = pulse_resistance_ohm(pulse, 10.0, BatteryParams())
        assert abs(r_mod / r_ref - 1.0) < 0.10, pulse["temp_K"]


def test_every_bounded_cell_figure_is_within_its_bound():
    figs = cell_figures()
    assert figs and all(f.ok for f in figs), [f.name for f in figs if not f.ok]


@pytest.mark.process
def test_cosim_validate_prints_json_and_exits_0():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "cosim.cli",
            "validate",
            "--only",
            "cell,pack,engine,motor",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    figs = json.loads(out.stdout)
    assert {f["group"] for f in figs} == {"cell", "pack", "engine", "motor"}
    for f in figs:
        assert {"name", "model", "reference", "error", "source", "ok"} <= set(f)
        assert f["source"]
    table = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "validate", "--only", "cell"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert table.returncode == 0 and "| cell | 1C discharge vs DFN" in table.stdout


@pytest.mark.process
def test_cosim_validate_unknown_group_is_one_line():
    out = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "validate", "--only", "cells"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode != 0
    assert out.stderr.strip().count("\n") == 0 and "cells" in out.stderr
    assert "Traceback" not in out.stderr
