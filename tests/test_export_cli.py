"""`vgnav export` and `vgnav import`: output, summaries, user errors, and atomic writes under kill -9."""

from __future__ import annotations

import builtins
import io
import itertools
import multiprocessing
import os
import random
import signal
import time
from collections.abc import Callable
from multiprocessing.synchronize import Event
from pathlib import Path

import pytest
import yaml

import app.cli as cli
from app.commands import export_cmd
from app.session import Session
from app.state_dir import CONFIG_FILE, default_state_dir
from core.config import Config, load_config, save_config, with_changes
from core.export import DEFAULT_NODE, FORMATS, export_config

Run = Callable[..., tuple[int, str, str]]


@pytest.fixture
def vgnav(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> Run:
    """`vgnav ARGS...` through the real dispatcher -> (status, stdout, stderr); the default state dir is empty."""
    monkeypatch.setattr(cli, "COMMANDS", ("export", "import"))
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "xdg-state"))

    def run(*argv: str) -> tuple[int, str, str]:
        status = cli.main([str(a) for a in argv])
        out = capsys.readouterr()
        return status, out.out, out.err
    return run


def test_cli_choices_match_core_export() -> None:
    assert export_cmd.FORMATS == FORMATS and export_cmd.DEFAULT_NODE == DEFAULT_NODE


def test_export_to_stdout_and_file(vgnav: Run, tmp_path: Path) -> None:
    status, out, err = vgnav("export", "--format", "ros1")
    assert status == 0 and out == export_config(Config(), "ros1").text
    assert err == f"vgnav export: exported the reference defaults (no saved config in {default_state_dir()})\n"
    config = with_changes(Config(), {"planner.k_nav": 0.8})
    save_config(config, tmp_path / "c.yaml")
    status, out, err = vgnav("export", "--config", tmp_path / "c.yaml", "--format", "ros2", "--node", "robot1",
                             "-o", tmp_path / "out" / "p.yaml")
    assert status == 0 and out == "" and "wrote" in err
    data = yaml.safe_load((tmp_path / "out" / "p.yaml").read_text())
    assert data["robot1"]["ros__parameters"]["k_nav"] == 0.8


def test_export_warns_about_mode_v(vgnav: Run, tmp_path: Path) -> None:
    save_config(with_changes(Config(), {"planner.mode": "V"}), tmp_path / "v.yaml")
    status, out, err = vgnav("export", "--config", tmp_path / "v.yaml", "--format", "ros1")
    assert status == 0 and "warning: planner.mode = V" in err and "gmtry_nav_mode: false" in out


def test_import_partial_file_onto_a_base(vgnav: Run, tmp_path: Path) -> None:
    base = with_changes(Config(), {"planner.k_dst": 0.4})
    save_config(base, tmp_path / "base.yaml")
    (tmp_path / "robot.yaml").write_text("k_nav: 0.7\nKP: 0.3\n")
    status, out, err = vgnav("import", tmp_path / "robot.yaml", "--config", tmp_path / "base.yaml",
                             "-o", tmp_path / "ours.yaml")
    assert status == 0 and out == ""
    assert load_config(tmp_path / "ours.yaml") == with_changes(base, {"planner.k_nav": 0.7, "motion.k_a": 0.3})
    assert "set 2 parameters" in err and "k_dst (planner.k_dst)" in err
    header = (tmp_path / "ours.yaml").read_text().split("\nversion:")[0]
    assert "#   k_dst (planner.k_dst)" in header and "#   k_nav (planner.k_nav)" not in header


def test_export_and_import_act_on_the_workbench_saved_config(vgnav: Run, tmp_path: Path, frame) -> None:
    state = tmp_path / "state"
    session = Session([frame], state_dir=state)
    session.update({"planner.k_nav": 0.77})
    session.close()                                               # the server stopped
    status, out, err = vgnav("export", "--state-dir", state, "--format", "ros1")
    assert status == 0 and yaml.safe_load(out)["k_nav"] == 0.77
    assert err == f"vgnav export: exported the workbench's saved config {state / CONFIG_FILE}\n"
    status, out, err = vgnav("export", "--state-dir", state, "--defaults", "--format", "ros1")
    assert yaml.safe_load(out)["k_nav"] == 0.5 and "exported the reference defaults (--defaults)" in err
    (tmp_path / "robot.yaml").write_text("KP: 0.3\n")
    status, out, err = vgnav("import", tmp_path / "robot.yaml", "--state-dir", state, "-o", tmp_path / "ours.yaml")
    assert status == 0 and f"kept from the workbench's saved config {state / CONFIG_FILE}" in err
    assert load_config(tmp_path / "ours.yaml") == with_changes(Config(), {"planner.k_nav": 0.77, "motion.k_a": 0.3})
    save_config(with_changes(Config(), {"planner.k_dst": 0.4}), default_state_dir() / CONFIG_FILE)
    status, out, err = vgnav("export", "--format", "ros1")                   # no --state-dir: serve's default
    assert yaml.safe_load(out)["k_dst"] == 0.4 and str(default_state_dir() / CONFIG_FILE) in err


def test_import_into_a_running_server_autosave_is_refused(vgnav: Run, tmp_path: Path, frame) -> None:
    state = tmp_path / "state"
    (tmp_path / "robot.yaml").write_text("k_nav: 0.6\n")
    session = Session([frame], state_dir=state)
    try:
        before = (state / CONFIG_FILE).read_text()
        status, _, err = vgnav("import", tmp_path / "robot.yaml", "-o", state / CONFIG_FILE)
        assert status == 2 and err.count("\n") == 1 and f"running vgnav server (pid {os.getpid()})" in err
        assert (state / CONFIG_FILE).read_text() == before
    finally:
        session.close()
    status = vgnav("import", tmp_path / "robot.yaml", "-o", state / CONFIG_FILE)[0]   # stopped: the next
    assert status == 0 and load_config(state / CONFIG_FILE).planner.k_nav == 0.6            # serve starts on it


def test_export_names_a_bad_saved_value_and_keeps_the_rest(vgnav: Run, tmp_path: Path) -> None:
    (tmp_path / CONFIG_FILE).write_text("planner: {k_nav: 0.77, k_dst: 50.0}\n")
    status, out, err = vgnav("export", "--state-dir", tmp_path, "--format", "ros1")
    assert status == 0 and yaml.safe_load(out)["k_nav"] == 0.77 and yaml.safe_load(out)["k_dst"] == 0.99
    assert err.startswith(f"vgnav export: warning: {tmp_path / CONFIG_FILE}: planner.k_dst = 50.0: ")
    assert (tmp_path / CONFIG_FILE).read_text() == "planner: {k_nav: 0.77, k_dst: 50.0}\n"   # export writes nothing


def test_import_dump_to_stdout(vgnav: Run, tmp_path: Path) -> None:
    (tmp_path / "dump").write_text("!!python/object/new:dynamic_reconfigure.encoding.Config\n"
                                   "dictitems: {min_threshold_red: 10.0, threshold_red: 0.0}\nstate: []\n")
    status, out, err = vgnav("import", tmp_path / "dump")
    assert status == 0 and yaml.safe_load(out)["visual"]["segmenter"]["min_red"] == 10.0
    assert "(reconfigure)" in err and "unused by the workbench: threshold_red" in err


@pytest.mark.parametrize("argv", [
    ("import", "{tmp}/robot.yaml", "-o", "{tmp}/ours.yaml"),
    ("import", "{tmp}/robot.yaml", "--format", "reconfigure", "-o", "{tmp}/ours.yaml"),
    ("import", "{tmp}/missing.yaml", "-o", "{tmp}/ours.yaml"),
    ("export", "--config", "{tmp}/robot.yaml", "--format", "ros1", "-o", "{tmp}/ours.yaml"),
    ("export", "--format", "ros1", "-o", "{tmp}/ours.yaml/inside"),
    ("export", "--format", "ros2", "--node", "no spaces", "-o", "{tmp}/ours.yaml"),
    ("export", "--state-dir", "{tmp}/mistyped", "--format", "ros1", "-o", "{tmp}/ours.yaml"),
    ("import", "{tmp}/robot.yaml", "--state-dir", "{tmp}/mistyped", "-o", "{tmp}/ours.yaml"),
])
def test_user_errors_exit_2_with_one_line_and_keep_the_old_file(vgnav: Run, tmp_path: Path,
                                                                  argv: tuple[str, ...]) -> None:
    (tmp_path / "robot.yaml").write_text("k_nav: 0.7\nKP: fast\n")
    (tmp_path / "ours.yaml").write_text("previous\n")
    status, out, err = vgnav(*(a.format(tmp=tmp_path) for a in argv))
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"vgnav {argv[0]}: error: ") and "Traceback" not in err
    assert (tmp_path / "ours.yaml").read_text() == "previous\n"


# ---- durability: kill -9 while writing ------------------------------------------------------------------

class _SlowFile:
    """A text file opened for writing whose writes reach the disk in 1 kB pieces, 2 ms apart (a slow disk)."""

    def __init__(self, handle: io.TextIOBase, in_write: Event) -> None:
        self._handle, self._in_write = handle, in_write

    def write(self, text: str) -> int:
        self._in_write.set()
        for start in range(0, len(text), 1024):
            self._handle.write(text[start:start + 1024])
            self._handle.flush()
            time.sleep(0.002)
        return len(text)

    def __getattr__(self, name: str) -> object:
        return getattr(self._handle, name)

    def __enter__(self) -> _SlowFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self._handle.close()


def _write_forever(argvs: list[list[str]], ready: Event, in_write: Event) -> None:
    """Child process: alternate two writes of the same file until killed.

    Every file opened for writing is slowed down (see _SlowFile) and announces its first write through
    `in_write`, so that the parent can kill the child while a file is half written.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)

    def slowed(opener: Callable[..., io.TextIOBase]) -> Callable[..., object]:
        def open_slowly(file: object, mode: str = "r", *args: object, **kwargs: object) -> object:
            handle = opener(file, mode, *args, **kwargs)
            return _SlowFile(handle, in_write) if "w" in mode and "b" not in mode else handle
        return open_slowly
    builtins.open = io.open = slowed(io.open)
    os.fdopen = slowed(os.fdopen)
    cli.COMMANDS = ("export", "import")
    for i in itertools.count():
        if cli.main(argvs[i % 2]) != 0:
            os._exit(3)
        if i == 1:
            ready.set()


@pytest.mark.parametrize("command", ["export", "import"])
def test_kill_9_while_writing_leaves_a_whole_file(vgnav: Run, tmp_path: Path, command: str) -> None:
    target = tmp_path / "out.yaml"
    argvs = []
    for name, k_nav in (("a", 0.6), ("b", 0.9)):
        config = with_changes(Config(), {"planner.k_nav": k_nav})
        if command == "export":
            save_config(config, tmp_path / f"{name}.yaml")
            argvs.append(["export", "--config", str(tmp_path / f"{name}.yaml"), "--format", "ros1", "-o", str(target)])
        else:
            (tmp_path / f"{name}.yaml").write_text(export_config(config, "ros1").text)
            argvs.append(["import", str(tmp_path / f"{name}.yaml"), "-o", str(target)])
    texts = []
    for argv in argvs:                            # what each write leaves; b is the file before the kills
        assert vgnav(*argv)[0] == 0
        texts.append(target.read_text())
    context = multiprocessing.get_context("fork")
    rng = random.Random(9)
    kills_in_write = 0
    for kill in range(4):
        ready, in_write = context.Event(), context.Event()
        child = context.Process(target=_write_forever, args=(argvs, ready, in_write), daemon=True)
        child.start()
        assert ready.wait(30), "the writer did not start"
        if kill % 2:                              # inside a write, with part of the file written
            in_write.clear()
            assert in_write.wait(10)
            time.sleep(rng.uniform(0.001, 0.012))
            kills_in_write += 1
        else:                                     # anywhere in the loop
            time.sleep(rng.uniform(0.0, 0.05))
        os.kill(child.pid, signal.SIGKILL)
        child.join(10)
        assert child.exitcode == -signal.SIGKILL
        assert target.read_text() in texts        # the old or the new file, never torn or missing
    # Each kill inside a write left its temp file behind (SIGKILL runs no cleanup), the target untouched.
    assert len(list(tmp_path.glob(".out.yaml.*.tmp"))) >= kills_in_write
    assert vgnav("import", target, "--format", "ros1" if command == "export" else "config")[0] == 0


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_the_exported_goal_says_it_is_where_the_node_drives(fmt: str) -> None:
    """Issue 24 item 9: gl_x / gl_y carry the config's goal (12, 6 by default), and the node drives there."""
    lines = {line.split(":", 1)[0].strip(): line for line in export_config(Config(), fmt).text.splitlines()
             if line.strip().startswith(("gl_x:", "gl_y:"))}
    assert set(lines) == {"gl_x", "gl_y"}
    for key, value in (("gl_x", "12.0"), ("gl_y", "6.0")):
        assert f"{key}: {value}" in lines[key] and "the goal the node drives to" in lines[key], lines[key]
        assert "set it for your run" in lines[key]
    assert yaml.safe_load(export_config(Config(), fmt).text) is not None
