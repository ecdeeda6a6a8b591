"""A fix to viser's browser client, shipped inside the GUI (viser offers no other way to run code in its page).

viser's client moves the camera while an arrow key (or W/A/S/D/Q/E) is held, unless the key went to a text
field. A slider's thumb is a `div role="slider"`, not a text field, so every arrow key that moves a focused
slider also starts a camera move: the view turns while the key is held, and each press requests a burst of
frames, which on software WebGL keeps the page's main thread busy for hundreds of milliseconds just when the
slider's result arrives. The script below stops key events from sliders on the <html> element: Mantine's own
handler (React's, on the root inside <body>) has already moved the slider, and viser's camera listener (on the
document) never sees them.

A second fix: viser's number input (Mantine's) drops every character that is not part of a number, so a typo
such as "abc" empties the field without a word, and leaves it empty although the server kept the value. The
script notes a dropped character beside the field, and a field left empty gets the value it had when it was
focused back (set as React expects, so nothing else changes), with "not a number: kept VALUE" beside it.

They run from the error handler of an image that cannot load (a data URL with no data: no request is made),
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


NUMBER_TYPO_JS = (
    "if (!window.__vgnavNumbers) { window.__vgnavNumbers = true; const kept = new WeakMap();"
    " const isNumber = (e) => e.target instanceof HTMLInputElement"
    " && e.target.classList.contains('mantine-NumberInput-input');"
    " const note = (input, text) => { const root = input.closest('.mantine-NumberInput-root') || input.parentElement;"
    " let n = root.querySelector('.vgnav-number-note'); if (!n) { n = document.createElement('div');"
    " n.className = 'vgnav-number-note'; n.style.cssText = 'color:#c92a2a;font-size:0.75em;margin-top:2px';"
    " root.append(n); } n.textContent = text; clearTimeout(n.vgnavTimer);"
    " n.vgnavTimer = setTimeout(() => n.remove(), 5000); };"
    " document.addEventListener('focusin', (e) => { if (isNumber(e)) kept.set(e.target, e.target.value); }, true);"
    " document.addEventListener('keydown', (e) => { if (isNumber(e) && e.key.length === 1 && !e.ctrlKey"
    " && !e.metaKey && !/[0-9.,eE+-]/.test(e.key)) note(e.target, `'${e.key}' is not part of a number`); }, true);"
    " document.addEventListener('focusout', (e) => { if (!isNumber(e)) return; const input = e.target;"
    " const before = kept.get(input); if (input.value.trim() !== '' || !before) return;"
    " Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set.call(input, before);"
    " input.dispatchEvent(new Event('input', { bubbles: true }));"
    " note(input, `not a number: kept ${before}`); }, true); }")


def add_client_fixes(gui: viser.GuiApi) -> viser.GuiHtmlHandle:
    """Add the (invisible) element that installs the fixes, in the current GUI container; keep it always mounted."""
    script = f"{SLIDER_KEYS_JS} {NUMBER_TYPO_JS}"
    return gui.add_html(f'<img alt="" src="data:image/gif;base64," style="display:none" '
                        f'onerror="{html.escape(script, quote=True)}">')
