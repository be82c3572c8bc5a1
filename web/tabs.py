"""Which tabs draw their 3D view light (`web/view3d.js`: without a GPU, at most 4 renders a
second), so that the server sends them the scene no faster than they draw it (`WebApp.scene_rate`).

A tab in the light mode clicks a button of the GUI's, `LIGHT_BUTTON` (in the folded "Plot
samples" folder); viser tells the server which tab clicked. A tab that never says (a GPU,
`?full3d`, a page without the script) counts as drawing in full.
"""

from __future__ import annotations

from typing import Any

LIGHT_SCENE_RATE_HZ = 8.0
"""The 3D scene's update rate while every tab draws its 3D view light: twice what such a tab
draws at its default cap (`?rate3d` changes the cap, not this), so the state it renders is at
most ~1/8 s old. Each scene update is messages the page applies whether it renders or not: at
x10 the page's bytes went from 76-115 kB/s to 47-56 kB/s with this rate (docs/web.md, "Session
38"). A design choice from the page's cap, not fitted to a figure."""

LIGHT_BUTTON = "3D light (reported by the page)"
"""The label of the button a tab in the light 3D mode clicks (web/view3d.js has the same)."""


class LightTabs:
    """The ids of the tabs that have said they draw light (set operations: one at a time under
    the GIL, from viser's callbacks and the render thread)."""

    def __init__(self) -> None:
        self.ids: set[int] = set()

    def told(self, event: Any) -> None:
        """The button's click (a viser GuiEvent): its tab draws light (a click handled after its
        tab has gone, `client` None, is ignored: its id would stay)."""
        if event.client_id is not None and event.client is not None:
            self.ids.add(event.client_id)

    def gone(self, client: Any) -> None:
        """A tab disconnected (a viser ClientHandle)."""
        self.ids.discard(client.client_id)

    def all_light(self, clients: dict[int, Any]) -> bool:
        """Every tab connected (one at least) has said it draws light."""
        return bool(clients) and all(cid in self.ids for cid in clients)
