"""The paper's experiments: D = 1000 beats D = 100 at reversals; `cosim paper` output shape."""

import json

import numpy as np
import pytest

from cosim.cli import main
from lever import kernel as K
from lever.human import HANDS
from lever.paper import run_experiment


def _reversal_error_N(tr: np.ndarray) -> float:
    """Rms force error within +-50 ms of the lever's velocity reversals."""
    v = tr[:, K.TR_V]
    e = tr[:, K.TR_FREF] - tr[:, K.TR_FMEAS]
    idx = np.nonzero(np.diff(np.sign(v[5000:])) != 0)[0] + 5000
    mask = np.zeros(len(v), dtype=bool)
    for i in idx:
        mask[max(0, i - 500) : i + 500] = True
    assert mask.any()
    return float(np.sqrt(np.mean(e[mask] ** 2)))


@pytest.mark.slow
@pytest.mark.parametrize("human", ["a", "b", "c"])
def test_high_D_lowers_friction_error_at_reversals(human):
    """Figure 13: friction pattern, m_md = 1.8 kg, D = 1000 vs D = 100 rad/s."""
    lo = run_experiment("friction", 100.0, 1.8, HANDS[human], 0.05, 4.0, keep_trace=True)
    hi = run_experiment("friction", 1000.0, 1.8, HANDS[human], 0.05, 4.0, keep_trace=True)
    assert _reversal_error_N(hi["trace"]) < _reversal_error_N(lo["trace"])


@pytest.mark.slow
@pytest.mark.parametrize("human", ["a", "b", "c"])
def test_high_D_rejects_device_friction_at_reversals(human):
    """Figures 12-13's point: the device's own friction flips at reversals and D = 1000 rejects
    it better than D = 100 (m_md = 1.8 kg). Free drive isolates that disturbance; with a pattern
    on, the pattern's own transients add to it (docs/lever.md)."""
    lo = run_experiment("free", 100.0, 1.8, HANDS[human], 0.05, 4.0, keep_trace=True)
    hi = run_experiment("free", 1000.0, 1.8, HANDS[human], 0.05, 4.0, keep_trace=True)
    assert _reversal_error_N(hi["trace"]) < 0.8 * _reversal_error_N(lo["trace"])


@pytest.mark.slow
def test_cosim_paper_json_and_figures(tmp_path, capsys):
    """Slow: `cosim paper` runs every figure's simulation and draws the PNGs."""
    assert main(["paper", "--quick", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    figs = {p["figure"] for p in out["panels"]}
    assert figs == {"12a", "12b", "13a", "13b", "14a", "14b", "15a", "15b", "16a", "16b"}
    for p in out["panels"]:
        assert set(p) >= {"figure", "pattern", "D_rad_s", "m_md_kg", "speed_m_s", "human"}
        assert p["rms_error_N"] <= p["peak_error_N"]
    assert {r["human"] for r in out["sweep"]} == {"a", "b", "c"}
    assert any(r["D_rad_s"] > 1000 for r in out["sweep"])
    assert any(r["m_md_kg"] < 0.5 for r in out["sweep"])
    assert all(isinstance(r["stable"], bool) for r in out["sweep"])
    assert (tmp_path / "fig16.png").stat().st_size > 10_000
    assert (tmp_path / "transfer_function.png").exists()


def test_cosim_paper_bad_out(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["paper", "--quick", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("human", ["a", "b", "c"])
def test_paper_optimum_per_hand_set(human):
    """D = 1000, m_md = 0.5 kg: stable with the grip for every hand set (linear poles and the
    simulated run), and better than m_md = 1.8 kg; bolted rigidly to the sensor the same hand
    makes the loop oscillate (docs/lever.md explains the non-collocated two-mass mode)."""
    from lever.device import DeviceParams
    from lever.paper import linear_stable

    dev = DeviceParams()
    grip = HANDS[human]
    best = run_experiment("friction", 1000.0, 0.5, grip, 0.05, 3.0)
    heavy = run_experiment("friction", 1000.0, 1.8, grip, 0.05, 3.0)
    assert best["sim_stable"] and linear_stable(dev, 1000.0, 0.5, grip)
    assert best["rms_error_N"] < heavy["rms_error_N"]
    rigid = grip.with_coupling("rigid")
    assert not linear_stable(dev, 1000.0, 0.5, rigid)
    assert not run_experiment("friction", 1000.0, 0.5, rigid, 0.05, 2.0)["sim_stable"]
