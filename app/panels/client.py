"""A fix to viser's browser client, shipped inside the GUI (viser offers no other way to run code in its page).

viser's client moves the camera while an arrow key (or W/A/S/D/Q/E) is held, unless the key went to a text
field. A slider's thumb is a `div role="slider"`, not a text field, so every arrow key that moves a focused
slider also starts a camera move: the view turns while the key is held, and each press requests a burst of
frames, which on software WebGL keeps the page's main thread busy for hundreds of milliseconds just when the
slider's result arrives. The script below stops key events from sliders on the <html> element: Mantine's own
handler (React's, on the root inside <body>) has already moved the slider, and viser's camera listener (on the
document) never sees them.

It runs from the error handler of an image that cannot load (a data URL with no data: no request is made),
once per page whatever remounts the panel.
"""

from __future__ import annotations

import html

import viser

SLIDER_KEYS_JS = ("if (!window.__vgnavSliderKeys) { window.__vgnavSliderKeys = true;"
                  " const stop = (e) => { if (e.target instanceof Element && e.target.closest('[role=slider]'))"
                  " e.stopPropagation(); };"
                  " document.documentElement.addEventListener('keydown', stop);"
                  " document.documentElement.addEventListener('keyup', stop); }")


def add_client_fixes(gui: viser.GuiApi) -> viser.GuiHtmlHandle:
    """Add the (invisible) element that installs the fix, in the current GUI container; keep it always mounted."""
    return gui.add_html(f'<img alt="" src="data:image/gif;base64," style="display:none" '
                        f'onerror="{html.escape(SLIDER_KEYS_JS, quote=True)}">')
