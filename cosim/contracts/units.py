"""Physical constants every package shares (SI, the unit in the name), with their sources."""

from __future__ import annotations

STROKE_M = 0.150
"""Usable travel of the power lever: 150 mm, as the seed paper's prototype (Hace 2019,
section 2.5)."""
