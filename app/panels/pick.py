"""The clicked LNP's numbers, above the tabs: seen whichever tab is open (the Method tab's sliders included)."""

from __future__ import annotations

import viser


class PickPanel:
    """A folder above the tab group, shown by a click on an LNP in the scene; Dismiss hides it."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.folder = gui.add_folder("Clicked LNP", expand_by_default=True, visible=False)
        with self.folder:
            self.text = gui.add_markdown("")
            self.dismiss = gui.add_button("Dismiss", hint="Hide these numbers (a click on another LNP shows its own).")
        self.dismiss.on_click(lambda _: self.hide())

    def show(self, text: str) -> None:
        """Show the markdown of a clicked LNP (app/scene/picking.py's describe_lnp)."""
        self.text.content = text
        self.folder.visible = True

    def hide(self) -> None:
        """Hide the numbers until the next click."""
        self.folder.visible = False
