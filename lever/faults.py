"""Fault bits of a lever device, as carried in `LeverState.faults` (cosim/contracts/messages.py).

A bit mask; 0 means healthy. The simulated device (lever/kernel.py) sets them; a real device
sets the same bits for the same conditions (docs/lever-protocol.md documents them for builders).

LATCHED bits stay set until `SimLever.clear_faults()` (a real device: until its reset
command); the others describe the current tick and clear themselves.
"""

from __future__ import annotations

SENSOR_NONFINITE = 1 << 0
"""LATCHED. A sensor gave NaN or inf (force sample, position sample or velocity estimate).
The motor force is zero from that tick on, and stays zero until the faults are cleared."""
MOTOR_DISABLED = 1 << 1
"""LATCHED. The motor is disabled (follows SENSOR_NONFINITE or a non-finite control output)."""
FORCE_LIMITED = 1 << 2
"""The control asked for more than the motor force limit this tick; the command was clamped."""
I2T_FOLDBACK = 1 << 3
"""The amplifier's I^2 t protection has folded the limit back to the continuous force."""
FORCE_SENSOR_CLIPPED = 1 << 4
"""The force sample hit the end of the ADC range this tick (the measured force is clipped)."""
SCENE_TIMEOUT = 1 << 5
"""No haptic scene for longer than the scene timeout: the patterns are fading to neutral."""
END_STOP = 1 << 6
"""The mechanism is pressed into an end stop this tick."""

NAMES: dict[int, str] = {
    SENSOR_NONFINITE: "sensor_nonfinite",
    MOTOR_DISABLED: "motor_disabled",
    FORCE_LIMITED: "force_limited",
    I2T_FOLDBACK: "i2t_foldback",
    FORCE_SENSOR_CLIPPED: "force_sensor_clipped",
    SCENE_TIMEOUT: "scene_timeout",
    END_STOP: "end_stop",
}

LATCHED = SENSOR_NONFINITE | MOTOR_DISABLED


def names(mask: int) -> list[str]:
    """The names of the bits set in `mask`, lowest bit first (unknown bits as "bit<N>")."""
    out = []
    for bit in range(32):
        if mask & (1 << bit):
            out.append(NAMES.get(1 << bit, f"bit{bit}"))
    return out
