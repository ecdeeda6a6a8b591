"""GUI controls built from the config model, and the path of a change from a control to the session.

Every leaf of `Config` (from `iter_params`) becomes a control: bounded numbers a slider with the model's range
and step, wide or unbounded ones a number field (validated by the model, so a typed out-of-range value is
reported instead of silently clamped), Literals a dropdown, bools a checkbox, strings a text field. Hints carry
the help line, the allowed range and the dotted path.

Changes reach the session in input order: the callbacks run on viser's event loop and only hand
(path, value) to one applier thread, which coalesces what is queued and calls `session.update`. The GUI is
kept in sync with the config changing elsewhere (undo, presets, the REST API) without feedback loops: a
control with a change in flight is never overwritten, and values pushed by the server are ignored on return.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import viser

from core.config import Config, ParamSpec, flatten, iter_params
from core.errors import ConfigError

from ..latest import LatestWorker, failure_text

log = logging.getLogger(__name__)

MAX_SLIDER_STEPS = 1000
UNIT_SUFFIXES = {"_m": "m", "_rad": "rad", "_s": "s", "_hz": "Hz", "_deg": "deg", "_px": "px", "_mps": "m/s",
                 "_radps": "rad/s", "_mps2": "m/s^2", "_radps2": "rad/s^2"}


def label_for(spec: ParamSpec) -> str:
    """The control label: the sub-section's short name, the leaf name without its unit suffix, the unit in
    brackets."""
    leaf = spec.path.rsplit(".", 1)[-1]
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if leaf.endswith(suffix):
            leaf = leaf[: -len(suffix)]
            break
    unit = f" ({spec.unit})" if spec.unit else ""
    return f"{spec.short} {leaf}{unit}".strip()


def hint_for(spec: ParamSpec) -> str:
    """The control's hint: help line, allowed range, reference key, dotted path."""
    parts = [spec.help]
    if spec.range_text():
        parts.append(f"Allowed: {spec.range_text()}.")
    if spec.ros1:
        parts.append(f"Reference key: {spec.ros1}.")
    parts.append(f"Default {spec.default!r}; path {spec.path}.")
    return " ".join(p for p in parts if p)


def _decimals(step: float) -> int:
    return max(0, -math.floor(math.log10(step) + 1e-9)) if step > 0 else 6


def slider_bounds(spec: ParamSpec) -> tuple[float, float, float] | None:
    """(min, max, step) of a slider for a bounded numeric parameter, or None when a number field fits better."""
    if spec.ge is None or spec.le is None or not spec.step:
        return None
    step = float(spec.step)
    if (spec.le - spec.ge) / step > MAX_SLIDER_STEPS:
        return None
    low = spec.ge + step if spec.lower_open else spec.ge
    high = spec.le - step if spec.upper_open else spec.le
    if spec.annotation is int:
        return int(math.ceil(low)), int(math.floor(high)), max(1, int(round(step)))
    return _round_inward(low, _decimals(step), up=True), _round_inward(high, _decimals(step), up=False), step


def _round_inward(value: float, decimals: int, *, up: bool) -> float:
    """`value` rounded to `decimals` towards the inside of the range (a bound of 1e-6 with a step of 0.01 gives a
    slider minimum of 0.01, not 0.0, which the model would refuse)."""
    scale = 10.0 ** decimals
    scaled = value * scale
    return round((math.ceil(scaled - 1e-6) if up else math.floor(scaled + 1e-6)) / scale, decimals)


class Control:
    """One config leaf and its GUI handle; converts between the handle's value and the config's."""

    def __init__(self, spec: ParamSpec, handle: Any, kind: str) -> None:
        self.spec, self.handle, self.kind = spec, handle, kind

    @property
    def path(self) -> str:
        """Dotted config path."""
        return self.spec.path

    def to_config(self, value: Any) -> Any:
        """The GUI value as the config stores it (rounded to the slider step, parsed lists)."""
        if self.kind == "slider" and self.spec.annotation is float and self.spec.step:
            return round(float(value), _decimals(float(self.spec.step)) + 2)
        if self.kind == "list":
            return [part.strip() for part in str(value).split(",") if part.strip()]
        if self.spec.annotation is int and isinstance(value, float) and value.is_integer():
            return int(value)
        return value

    def to_gui(self, value: Any) -> Any:
        """The config value as the handle shows it."""
        if self.kind == "list":
            return ", ".join(value)
        if self.kind == "number" and self.spec.annotation is int:
            return int(value)
        return value

    def shows(self, value: Any) -> bool:
        """True when the handle already shows the config `value` (within a hundredth of a step for floats)."""
        current = self.handle.value
        if isinstance(value, float) and isinstance(current, (int, float)):
            tolerance = (float(self.spec.step) if self.spec.step else abs(value) * 1e-9 + 1e-12) * 0.01
            return abs(float(current) - value) <= tolerance
        return current == self.to_gui(value)


def make_control(gui: viser.GuiApi, spec: ParamSpec) -> Control | None:
    """A GUI control for `spec` in the current container (None for leaves the GUI builds itself)."""
    label, hint, value = label_for(spec), hint_for(spec), spec.value
    if spec.path == "visual.segmenter.navigable_classes" or spec.path == "version":
        return None
    if spec.annotation is bool:
        return Control(spec, gui.add_checkbox(label, bool(value), hint=hint), "checkbox")
    if spec.choices:
        options = tuple(str(c) for c in spec.choices)
        return Control(spec, gui.add_dropdown(label, options, initial_value=str(value), hint=hint), "dropdown")
    if spec.annotation == list[str]:
        return Control(spec, gui.add_text(label, ", ".join(value), hint=hint + " Comma-separated."), "list")
    if spec.annotation is str:
        return Control(spec, gui.add_text(label, str(value), hint=hint), "text")
    bounds = slider_bounds(spec)
    if bounds is not None:
        low, high, step = bounds
        shown = min(max(value, low), high)
        return Control(spec, gui.add_slider(label, low, high, step, type(low)(shown), hint=hint), "slider")
    initial = int(value) if spec.annotation is int else float(value)
    return Control(spec, gui.add_number(label, initial, step=spec.step or None, hint=hint), "number")


class Applier:
    """Applies GUI changes to the session in the order they were made, coalescing what is queued (one thread)."""

    def __init__(self, apply: Callable[[dict[str, Any]], int], on_error: Callable[[str, list[str]], None],
                 on_applied: Callable[[int, float], None] | None = None) -> None:
        self._apply, self._on_error, self._on_applied = apply, on_error, on_applied
        self._pending: dict[str, Any] = {}
        self._stamp: float | None = None      # arrival (perf_counter s) of the oldest queued change
        self._lock = threading.Lock()
        self._worker = LatestWorker("vgnav-gui-applier", on_error=lambda exc: on_error(failure_text(exc), []))

    def submit(self, changes: dict[str, Any], stamp: float | None = None) -> None:
        """Queue changes (dotted path -> value) that arrived at `stamp` (perf_counter s); a later value for the
        same path replaces a queued one."""
        stamp = time.perf_counter() if stamp is None else stamp
        with self._lock:
            self._pending.update(changes)
            self._stamp = stamp if self._stamp is None else min(self._stamp, stamp)
            self._worker.submit(self._apply_pending)

    def idle(self, timeout: float = 10.0) -> bool:
        """Wait until everything submitted has been applied; False on timeout."""
        return self._worker.wait_idle(timeout)

    def close(self) -> None:
        """Stop the thread."""
        self._worker.close()

    def _apply_pending(self) -> None:
        with self._lock:
            changes, self._pending = self._pending, {}
            stamp, self._stamp = self._stamp, None
        if changes:
            self._apply_all(changes, stamp)

    def _apply_all(self, changes: dict[str, Any], stamp: float | None) -> None:
        try:
            self._applied(self._apply(changes), stamp)
            return
        except ConfigError as exc:
            if len(changes) == 1:
                self._on_error(str(exc), list(changes))
                return
        for path, value in changes.items():   # apply what is valid, report the rest
            try:
                self._applied(self._apply({path: value}), stamp)
            except ConfigError as exc:
                self._on_error(str(exc), [path])

    def _applied(self, generation: int, stamp: float | None) -> None:
        if self._on_applied is not None and stamp is not None:
            self._on_applied(generation, stamp)


class ParamControls:
    """The controls of every config leaf, the applier, and the sync from config to GUI."""

    def __init__(self, gui: viser.GuiApi, apply: Callable[[dict[str, Any]], int],
                 current: Callable[[], Config], on_error: Callable[[str, list[str]], None],
                 on_applied: Callable[[int, float], None] | None = None) -> None:
        self.gui, self._current, self._on_error = gui, current, on_error
        self.controls: dict[str, Control] = {}
        self._inflight: dict[str, Any] = {}
        self._shown: dict[str, Any] = {}    # what each control showed after the last sync or user change
        self._lock = threading.RLock()       # re-entrant: a handle's synchronous callbacks run inside _show
        self.applier = Applier(apply, self._failed, on_applied)
        self._specs = {spec.path: spec for spec in iter_params(current())}

    def spec(self, path: str) -> ParamSpec:
        """The ParamSpec of a path."""
        return self._specs[path]

    def add(self, path: str) -> Control | None:
        """Create the control of one leaf in the current GUI container."""
        control = make_control(self.gui, self._specs[path])
        if control is None:
            return None
        self.controls[path] = control
        self._shown[path] = control.handle.value

        async def changed(event: viser.GuiEvent) -> None:
            if event.client is None:        # pushed by the server (sync): not a user change
                return
            shown = control.handle.value
            with self._lock:
                self._shown[path] = shown
            self.submit(path, control.to_config(shown), time.perf_counter())

        control.handle.on_update(changed)
        return control

    def submit(self, path: str, value: Any, stamp: float | None = None) -> None:
        """A user change of `path` (from a control or a composite widget such as the class checkboxes) that
        arrived at `stamp` (perf_counter s)."""
        with self._lock:
            self._inflight[path] = value
        self.applier.submit({path: value}, stamp)

    def inflight(self, path: str) -> bool:
        """True while a user change of `path` has not reached the session's config yet."""
        with self._lock:
            return path in self._inflight

    def sync(self, config: Config) -> None:
        """Show `config` in every control that has no change of its own in flight."""
        flat = flatten(config.model_dump())
        with self._lock:
            for path, value in list(self._inflight.items()):
                if flat.get(path) == value:
                    del self._inflight[path]        # the session has caught up with this control
        for path, control in self.controls.items():
            with self._lock:
                self._show(path, control, flat[path])

    def _show(self, path: str, control: Control, value: Any) -> None:
        """Write the config `value` into one control unless a user change of it is in flight (lock held).

        A browser's change sets the handle's value before its callback queues the change: a handle that no longer
        shows what the last sync or user change left there holds such a change, and writing over it would
        submit the old value in the user's name."""
        if path in self._inflight:
            return
        if control.shows(value):
            self._shown[path] = control.handle.value
            return
        if control.handle.value != self._shown.get(path, control.handle.value):
            return
        try:
            control.handle.value = control.to_gui(value)
        except Exception:                     # a value the widget cannot show must not stop the sync
            log.exception("cannot show %s = %r", path, value)
        self._shown[path] = control.handle.value

    def _failed(self, message: str, paths: list[str]) -> None:
        with self._lock:
            for path in paths:
                self._inflight.pop(path, None)
        self._on_error(message, paths)
        self.sync(self._current())            # put the rejected controls back to the config's values

    def close(self) -> None:
        """Stop the applier thread."""
        self.applier.close()

