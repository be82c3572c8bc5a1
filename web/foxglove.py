"""The Foxglove layout the project ships (docs/foxglove-layout.json) for its MCAP recordings.

Foxglove (the desktop app or app.foxglove.dev) opens a recording of `cosim run` as it is: JSON
messages with a JSON schema a channel, topics `flightdeck/<run>/<key>`. The layout gives it
four plots (power demanded / available / delivered, SoC, lever position and intent, force
reference / measured), a state-transitions panel of the host's events (phases, failures,
fail-safe, commands) and of the power-flow case, which are the event markers, and a raw view
of the events. Foxglove then gives what the browser view does not: picking any field, zoom,
pan and a cursor across every plot.

`python -m web.foxglove [--run RUN]` prints the layout for another run id.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

PLOTS: tuple[tuple[str, str, tuple[tuple[str, str, str], ...]], ...] = (
    (
        "Plot!power",
        "Power (W)",
        (
            ("host/powertrain", "powerd_W", "demanded"),
            ("host/powertrain", "powera_W", "available"),
            ("host/powertrain", "power_shaft_W", "delivered"),
        ),
    ),
    ("Plot!soc", "State of charge", (("host/powertrain", "soc_norm", "SoC"),)),
    (
        "Plot!lever",
        "Lever position (m)",
        (
            ("lever/state", "position_m", "position"),
            ("lever/intent", "position_m", "intent"),
        ),
    ),
    (
        "Plot!force",
        "Force (N)",
        (
            ("lever/state", "force_ref_N", "reference"),
            ("lever/state", "force_meas_N", "measured"),
        ),
    ),
)
EVENTS = (("host/events", "kind", "events"), ("host/powertrain", "flow_case", "flow case"))


def path(run: str, key: str, field: str) -> str:
    """A Foxglove message path: the topic quoted (it does not start with '/'), then a field."""
    return f'"flightdeck/{run}/{key}".{field}'


def layout(run: str = "default") -> dict[str, Any]:
    config: dict[str, Any] = {}
    for pid, title, series in PLOTS:
        config[pid] = {
            "foxglovePanelTitle": title,
            "paths": [
                {
                    "value": path(run, k, f),
                    "enabled": True,
                    "timestampMethod": "receiveTime",
                    "label": label,
                }
                for k, f, label in series
            ],
            "showXAxisLabels": True,
            "showYAxisLabels": True,
            "showLegend": True,
            "legendDisplay": "floating",
            "isSynced": True,
            "xAxisVal": "timestamp",
        }
    config["StateTransitions!events"] = {
        "foxglovePanelTitle": "Events and flow case",
        "paths": [
            {"value": path(run, k, f), "timestampMethod": "receiveTime", "label": label}
            for k, f, label in EVENTS
        ],
        "isSynced": True,
    }
    config["RawMessages!events"] = {
        "foxglovePanelTitle": "Last event",
        "topicPath": f'"flightdeck/{run}/host/events"',
        "diffEnabled": False,
        "expansion": "all",
    }
    tree = {
        "direction": "row",
        "first": {
            "direction": "column",
            "first": {"direction": "column", "first": "Plot!power", "second": "Plot!soc"},
            "second": {"direction": "column", "first": "Plot!lever", "second": "Plot!force"},
        },
        "second": {
            "direction": "column",
            "first": "StateTransitions!events",
            "second": "RawMessages!events",
            "splitPercentage": 60,
        },
        "splitPercentage": 70,
    }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": tree,
    }


def main() -> None:
    p = argparse.ArgumentParser(description="print the Foxglove layout for a run id")
    p.add_argument("--run", default="default")
    print(json.dumps(layout(p.parse_args().run), indent=2))


if __name__ == "__main__":
    main()
