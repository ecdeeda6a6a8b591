"""Config history and files: undo / redo / reset all (at the top of the panel), presets (the built-in procedures
first, read-only, then the user's saved configs; save, load, upload), the diff against the reference defaults,
resetting one field, and downloads: our config YAML and the robot parameter files.

A built-in preset (`core.presets`) sets the method's procedure options and keeps every tuned value; a saved preset
is a whole config and replaces the current one. Both loads are one undoable change."""

from __future__ import annotations

import html
import re
import time
from collections.abc import Callable
from pathlib import Path

import viser

from core.config import Config, config_to_yaml, flatten, load_config, save_config
from core.errors import VGNavError
from core.presets import PRESETS, apply_preset, matching_preset, procedure_diff

from ..session import Session

ROBOT_FORMATS = {"ROS 1 vg_nav.yaml": ("ros1", "vg_nav.yaml"), "ROS 2 parameters": ("ros2", "vg_nav_ros2.yaml"),
                 "dynamic_reconfigure (segmenter)": ("reconfigure", "segmenter_reconfigure.yaml"),
                 "our config YAML": ("config", "vgnav_config.yaml")}
BUILT_IN = " (built-in)"          # the dropdown's label of a built-in preset: its name and this
DEFAULTS = flatten(Config().model_dump())


def add_history(gui: viser.GuiApi, session: Session,
                on_changed: Callable[[int, float], None]) -> viser.GuiButtonGroupHandle:
    """The undo / redo / reset-all buttons; `on_changed(generation, stamp)` after a click that changed the config
    (stamp: the click's arrival, perf_counter s)."""
    history = gui.add_button_group("Config", ("undo", "redo", "reset all"))

    @history.on_click
    def _(event: viser.GuiEvent) -> None:
        stamp, choice = time.perf_counter(), history.value
        if choice == "reset all":
            on_changed(session.reset(), stamp)
        elif {"undo": session.undo, "redo": session.redo}[choice]():
            on_changed(session.generation, stamp)

    return history


class PresetsPanel:
    """Presets and files."""

    def __init__(self, gui: viser.GuiApi, session: Session, *, preset_dir: Path | None,
                 on_error: Callable[[str], None]) -> None:
        self.session, self.preset_dir, self._on_error = session, preset_dir, on_error
        self._shown: Config | None = None
        self.preset_name = gui.add_text("Preset name", "my-robot", hint="Letters, digits, - and _.")
        save = gui.add_button("Save preset", icon=viser.Icon.DEVICE_FLOPPY, disabled=preset_dir is None)
        self.presets = gui.add_dropdown("Preset", self._preset_names())
        self.preset_info = gui.add_html(self._preset_info(self.presets.value))
        load = gui.add_button("Load preset", icon=viser.Icon.FOLDER_OPEN)
        upload = gui.add_upload_button("Load a config file", icon=viser.Icon.UPLOAD, mime_type=".yaml,.yml,.json",
                                       hint="Our config YAML or a robot file (ROS 1 / ROS 2 / dynamic_reconfigure).")
        self.diff = gui.add_html("")
        self.field = gui.add_dropdown("Changed parameter", ("(none)",))
        reset_field = gui.add_button("Reset this parameter", icon=viser.Icon.ARROW_BACK_UP)
        self.format = gui.add_dropdown("Download as", tuple(ROBOT_FORMATS), initial_value="our config YAML")
        download = gui.add_button("Download config", icon=viser.Icon.DOWNLOAD)

        @save.on_click
        def _(event: viser.GuiEvent) -> None:
            self.save(self.preset_name.value)

        @load.on_click
        def _(event: viser.GuiEvent) -> None:
            self.load(self.presets.value.removesuffix(BUILT_IN))

        @self.presets.on_update
        def _(event: viser.GuiEvent) -> None:
            self.preset_info.content = self._preset_info(self.presets.value)

        @upload.on_upload
        def _(event: viser.GuiEvent) -> None:
            self.load_text(upload.value.content, upload.value.name)

        @reset_field.on_click
        def _(event: viser.GuiEvent) -> None:
            if self.field.value != "(none)":
                self._guard(lambda: session.reset(self.field.value.split(" ", 1)[0]))

        @download.on_click
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                name, text = self.export(self.format.value)
                event.client.send_file_download(name, text.encode(), save_immediately=True)

    def _guard(self, action: Callable[[], object]) -> bool:
        try:
            action()
        except VGNavError as exc:
            self._on_error(str(exc))
            return False
        self._on_error("")
        return True

    # ---------------------------------------------------------------- presets
    def _preset_names(self) -> tuple[str, ...]:
        """The built-in presets (labelled so), then the saved ones of the state dir."""
        built_in = tuple(f"{name}{BUILT_IN}" for name in PRESETS)
        if self.preset_dir is None or not self.preset_dir.is_dir():
            return built_in
        return built_in + tuple(sorted(p.stem for p in self.preset_dir.glob("*.yaml") if p.stem not in PRESETS))

    @staticmethod
    def _preset_info(label: str) -> str:
        name = label.removesuffix(BUILT_IN)
        built_in = label.endswith(BUILT_IN)
        text = (f"{PRESETS[name].help}: sets the procedure options, keeps your tuned values" if built_in
                else "a saved config: loading it replaces the current one")
        return f'<div data-testid="preset-info" style="font-size:0.72em;color:#555">{html.escape(text)}</div>'

    def save(self, name: str) -> None:
        """Save the current config as preset `name` (state_dir/presets/NAME.yaml, atomic); built-in names are
        refused."""
        if self.preset_dir is None:
            self._on_error("no state directory: presets cannot be saved")
            return
        if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", name):
            self._on_error(f"preset name {name!r}: use 1-64 letters, digits, - or _")
            return
        if name in PRESETS:
            self._on_error(f"preset name {name!r} is a built-in preset (read-only): choose another name")
            return
        save_config(self.session.config, self.preset_dir / f"{name}.yaml")
        self.presets.options = self._preset_names()
        self.presets.value = name
        self._on_error("")

    def load(self, name: str) -> None:
        """Apply built-in preset `name` (its procedure over the current config) or make saved preset `name` the
        current config; undoable."""
        if name in PRESETS:
            self._guard(lambda: self.session.set_config(apply_preset(self.session.config, name)))
        elif self.preset_dir is not None:
            self._guard(lambda: self.session.set_config(load_config(self.preset_dir / f"{name}.yaml")))

    def load_text(self, content: bytes, name: str) -> None:
        """Apply an uploaded config or robot file; nothing changes when it does not validate."""
        from core.export import import_config

        try:
            text = content.decode("utf-8")
        except UnicodeDecodeError:
            self._on_error(f"{name}: not a text file (not UTF-8)")
            return
        self._guard(lambda: self.session.set_config(import_config(text, base=self.session.config,
                                                                  source=name).config))

    def export(self, label: str) -> tuple[str, str]:
        """(file name, text) of the current config in the format named `label`."""
        from core.export import export_config

        fmt, filename = ROBOT_FORMATS[label]
        if fmt == "config":
            return filename, config_to_yaml(self.session.config)
        return filename, export_config(self.session.config, fmt).text

    # ------------------------------------------------------------------- sync
    def show(self, config: Config) -> None:
        """Show the diff against the defaults and offer its fields for reset (when the config changed)."""
        if config is self._shown:
            return
        self._shown = config
        current = flatten(config.model_dump())
        diff = {path: (DEFAULTS[path], value) for path, value in current.items() if DEFAULTS.get(path) != value}
        procedure = _procedure_html(config)
        if not diff:
            self.diff.content = f'{procedure}<div data-testid="diff" style="font-size:0.75em;color:#777">All ' \
                                'parameters at the reference defaults.</div>'
        else:
            cell = '<td style="overflow-wrap:anywhere">'      # long paths and values wrap inside the panel
            rows = "".join(f"<tr>{cell}{html.escape(path)}</td>{cell}{html.escape(repr(old))}</td>"
                           f"{cell}<b>{html.escape(repr(new))}</b></td></tr>" for path, (old, new) in diff.items())
            self.diff.content = (f'{procedure}<table data-testid="diff" style="font-size:0.72em;width:100%;'
                                 f'table-layout:fixed"><col style="width:52%"><col><col><tr>'
                                 f'<th align="left">changed</th><th align="left">default</th>'
                                 f'<th align="left">now</th></tr>{rows}</table>')
        options = tuple(f"{path} = {new!r}" for path, (_, new) in diff.items()) or ("(none)",)
        if tuple(self.field.options) != options:
            self.field.options = options


def _procedure_html(config: Config) -> str:
    """One line: which preset's procedure the config follows (or how many options differ from the node's)."""
    named = matching_preset(config)
    if named == "reference":
        text, colour = "Procedure: the node's (preset reference).", "#2a7"
    elif named is not None:
        text, colour = f"Procedure: preset {named}, not the node's.", "#c60"
    else:
        text, colour = (f"Procedure: not the node's in {len(procedure_diff(config))} option(s) (load the reference "
                        "preset to set them back)."), "#c60"
    text = html.escape(text, quote=False)
    return f'<div data-testid="procedure" style="font-size:0.75em;color:{colour}">{text}</div>'
