"""`vgnav serve`: open the live 3D workbench in a browser on a source, the shipped sample, or the simulator."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from app.commands.preset_opt import add_preset_option, procedure_note, with_preset
from app.commands.topic_args import add_topic_args, named_topics
from app.state_dir import default_state_dir

if TYPE_CHECKING:
    from app.session import Session

STATE_DIR_HELP = (f"the workbench's state directory: its autosaved config and frame, one server at a time "
                  f"(default {default_state_dir()})")


DEFAULT_SIM = "mud_behind"       # `--sim` alone: core.sim.world.STUDY_SCENARIO (literal: --help imports no engine)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `serve` command."""
    parser = subparsers.add_parser(
        "serve", help="open the live 3D workbench in a browser",
        description="Serve the workbench: a viser 3D scene of every intermediate of the method and a GUI built "
                    "from the config model. The config and the current frame are autosaved to the state directory "
                    "and restored on the next start. Binds 127.0.0.1 unless --host says otherwise.")
    parser.add_argument("source", nargs="?", default=None, metavar="SOURCE",
                        help="a bag (.bag, ROS 2 folder, .mcap), a frame folder, one file, or 'sample' (default: "
                             "the autosaved source, else the shipped sample)")
    parser.add_argument("--connect", metavar="URL",
                        help="follow a running robot: the ws:// or wss:// URL of its Foxglove WebSocket server "
                             "(foxglove_bridge, port 8765); its frames replace SOURCE once they arrive")
    add_topic_args(parser, what=" (with --connect; default: chosen by message type)")
    parser.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1; 0.0.0.0 = all)")
    parser.add_argument("--port", type=int, default=8080,
                        help="port to try first (default 8080; when busy, the next free one is used and said)")
    parser.add_argument("--strict-port", action="store_true", help="fail when --port is busy instead of moving on")
    parser.add_argument("--config", metavar="FILE", help="config YAML to start from (instead of the autosaved one)")
    add_preset_option(parser)
    parser.add_argument("--sim", metavar="SCENARIO", nargs="?", const=DEFAULT_SIM,
                        help=f"drive the simulator live instead of a source, from SCENARIO's start to its goal "
                             f"(--sim alone: {DEFAULT_SIM}, the robot facing away from a goal whose straight path "
                             "crosses mud; or e.g. paper_hsg)")
    parser.add_argument("--world", metavar="FILE", help="with --sim: the world, ours (.yaml) or a Gazebo SDF world "
                                                        "(.world, .sdf) (default: the shipped world holding the "
                                                        "scenario: mud_detour.yaml, or grass_mud.yaml for paper_hsg, "
                                                        "paper_flat and mud_lobe)")
    parser.add_argument("--model-path", action="append", default=[], metavar="DIRS",
                        help="with --world FILE.world: folders (colon-separated) holding its model://NAME models")
    parser.add_argument("--stand-ins", metavar="FILE", help="with --world FILE.world: stand-ins and classes YAML")
    parser.add_argument("--state-dir", metavar="STATE_DIR", help=STATE_DIR_HELP)
    parser.add_argument("--token", help="token an exposed server requires (default: generated and printed when "
                                        "--host is not a loopback address)")
    parser.add_argument("--data-dir", metavar="DATA_DIR",
                        help="folder uploads go to (from the dashboard and the REST API: DATA_DIR/NAME; from the 3D "
                             "scene: DATA_DIR/uploads/NAME) and the browser opens sources from (default "
                             "STATE_DIR/data)")
    parser.add_argument("--tune-storage", metavar="URL",
                        help="database URL of the tuning studies POST /api/tune runs (default: SQLite files in "
                             "STATE_DIR/tune); requests may name only this or a SQLite file there")
    parser.set_defaults(func=run)


def build_session(args: argparse.Namespace):
    """The Session the command serves: config and frame from --config / the autosave, source from the args."""
    from app.session import Session
    from app.state_dir import CONFIG_FILE, StateDirLock, restore_state
    from app.workbench import open_path
    from core.config import Config, load_config

    if getattr(args, "connect", None):
        from core.errors import VGNavError
        from core.io.foxglove import check_url

        if args.sim:
            raise VGNavError("--connect and --sim exclude each other: follow a robot or drive the simulator")
        check_url(args.connect)                 # a malformed URL fails before anything starts
    state_dir = Path(args.state_dir) if args.state_dir else default_state_dir()
    StateDirLock(state_dir).release()      # in use by another server: say so before reading or starting anything
    restored = restore_state(state_dir)
    for problem in restored.problems:
        print(f"vgnav serve: warning: {problem}", file=sys.stderr)
    if restored.kept is not None:
        print(f"vgnav serve: kept the saved config as {restored.kept}; the next change rewrites "
              f"{state_dir / CONFIG_FILE} with the values in use", file=sys.stderr)
    config = load_config(args.config) if args.config else restored.config       # None: the reference defaults
    if getattr(args, "preset", None):
        config = with_preset(config or Config(), args)
    note = procedure_note(config) if config is not None else None
    if note:
        print(f"vgnav serve: note: {note}", file=sys.stderr)
    state = restored.state
    if args.sim:
        from app.livesim import LiveSource
        from core.sim import Simulator, load_world, shipped_world_for

        world = load_world(args.world or shipped_world_for(args.sim), model_path=tuple(args.model_path),
                           stand_ins=args.stand_ins,
                           warn=lambda line: print(f"vgnav serve: warning: {line}", file=sys.stderr))
        source, name = LiveSource(Simulator(world, config, scenario=args.sim)), f"sim:{args.sim}"
        return Session(source, source_name=name, config=config, state_dir=state_dir), state_dir
    path = args.source or _saved_source(state) or "sample"
    source, name = open_path(path, config)
    index = int(state.get("frame_index", 0)) if state.get("source") == name else 0
    index = index if 0 <= index < len(source) else 0
    return Session(source, source_name=name, config=config, state_dir=state_dir, frame_index=index), state_dir


def _saved_source(state: dict) -> str | None:
    saved = state.get("source")
    if saved == "sample" or (isinstance(saved, str) and Path(saved).exists()):
        return saved
    return None


def run(args: argparse.Namespace) -> int:
    """Serve until interrupted; prints the URL with the port really bound."""
    import torch

    from core.sgp import kernels_cpu

    torch.set_flush_denormal(True)
    kernels_cpu.defer()     # the first frames fit on torch's blocks; the compiled kernels load once it serves
    session, state_dir = build_session(args)
    try:
        _serve(args, session, state_dir)
    finally:
        session.close()            # also when the server cannot start: the state dir is free again at once
    return 0


def _serve(args: argparse.Namespace, session: Session, state_dir: Path) -> None:
    from app.rest.server import start_server

    data_dir = Path(args.data_dir) if args.data_dir else state_dir / "data"
    handle = start_server(session, host=args.host, port=args.port, token=args.token, data_dir=data_dir,
                          state_dir=state_dir, strict_port=args.strict_port, tune_storage=args.tune_storage)
    try:
        if args.port not in (0, handle.port):
            print(f"vgnav serve: port {args.port} is busy: serving on {handle.port} (--strict-port fails instead)",
                  file=sys.stderr, flush=True)
        if session.state_lock is not None:
            session.state_lock.record(url=handle.url.split("?")[0])
        from core.sgp import kernels_cpu

        kernels_cpu.warm_up_in_background()
        if args.sim:
            from app.livesim import attach_live_sim

            attach_live_sim(handle.scene.workbench, args.sim)
        if args.connect:
            _connect(session, args)
        base = handle.url.split("?")[0]
        # On loopback the browser talks to viser directly (lowest latency); exposed, only through the token proxy.
        scene_url = f"http://127.0.0.1:{handle.scene_port}" if handle.token is None else \
            f"{base}scene/?token={handle.token}"
        print(f"VG-Nav Workbench: {scene_url}  (source: {session.source_name}; state: {state_dir})", flush=True)
        print(f"  dashboard and REST API: {handle.url}  (API docs: {base}docs)", flush=True)
        if handle.token:
            print(f"  exposed on {args.host}: every request needs the token (open a URL above once, or send "
                  f"'Authorization: Bearer {handle.token}')", file=sys.stderr, flush=True)
        threading.Event().wait()
    finally:
        from app.live import live_link

        live_link(session).close()
        handle.stop()
        print("vgnav serve: stopped", file=sys.stderr)


def _connect(session: Session, args: argparse.Namespace) -> None:
    """Follow the robot at --connect; when it cannot be reached, say why and serve on (the Frames tab retries)."""
    from app.live import live_link
    from core.errors import VGNavError

    try:
        live_link(session).connect(args.connect, named=named_topics(args))
    except VGNavError as exc:
        print(f"vgnav serve: warning: --connect: {exc}; serving {session.source_name} (connect again from the "
              f"Frames tab)", file=sys.stderr, flush=True)
        return
    print(f"vgnav serve: following the robot at {args.connect}", file=sys.stderr, flush=True)
