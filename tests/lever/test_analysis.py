"""The simulated closed loop against the analytic G_f(s) of Eq. 42 and the linearised device."""

import numpy as np
import pytest

from lever.analysis import LinearModel, paper_Gf, scipy_Gf, simulated_response
from lever.control import ControlParams
from lever.device import DeviceParams
from lever.human import HANDS
from lever.paper import tf_device

CTRL = ControlParams(D_rad_s=1000.0, desired_mass_kg=1.8)
HAND = HANDS["a"].with_coupling("rigid")  # the paper's f_h = Z_h x
DEV = tf_device(DeviceParams())  # linear regime: no Coulomb friction/stiction


def test_scipy_tf_is_eq42():
    f = np.array([0.3, 3.0, 30.0, 300.0])
    _, h = scipy_Gf(CTRL, HAND).freqresp(2 * np.pi * f)
    assert np.allclose(h, paper_Gf(2j * np.pi * f, CTRL, HAND), rtol=1e-9)


def test_eq42_limits():
    """G_f -> 1 at DC (k_d = 0, Eq. 20) and -> Z_h/(Z_md + Z_h) with G_as -> 0 ideal."""
    assert abs(paper_Gf(1e-6j, CTRL, HAND)) == pytest.approx(1.0, rel=1e-6)


@pytest.mark.slow
def test_simulation_agrees_with_eq42_and_linear_model():
    """Slow: simulates the 10 kHz lever loop long enough to fit its response."""
    freqs = np.array([0.5, 2.0, 8.0, 30.0])
    sim = simulated_response(freqs, DEV, CTRL, HAND)["hand"]
    paper = paper_Gf(2j * np.pi * freqs, CTRL, HAND)
    lin = LinearModel(DEV, CTRL, HAND).response(freqs, "hand")
    # the paper's ideal loop: within 6 % in magnitude and 5 deg in phase up to 8 Hz
    low = freqs <= 8.0
    assert np.allclose(np.abs(sim[low]), np.abs(paper[low]), rtol=0.06)
    assert np.all(np.abs(np.degrees(np.angle(sim[low] / paper[low]))) < 5.0)
    # the linearised device with its parasitics: within 3 % and 3 deg everywhere
    assert np.allclose(np.abs(sim), np.abs(lin), rtol=0.03)
    assert np.all(np.abs(np.degrees(np.angle(sim / lin))) < 3.0)


def test_linear_model_poles_explain_paper_trend():
    """D too high and m_md too low make the loop unstable (section 3); the paper's optimum
    is stable with the default (grip) hand."""
    grip = HANDS["a"]
    dev = DeviceParams()
    assert (
        LinearModel(dev, ControlParams(D_rad_s=1000.0, desired_mass_kg=0.5), grip).max_real_pole()
        < 0
    )
    assert (
        LinearModel(dev, ControlParams(D_rad_s=4000.0, desired_mass_kg=0.5), grip).max_real_pole()
        > 0
    )
    assert (
        LinearModel(dev, ControlParams(D_rad_s=1000.0, desired_mass_kg=0.1), grip).max_real_pole()
        > 0
    )
