"""`vgnav sim`: closed-loop trials in the grass-mud simulator, Table I beside the paper's, a JSON report and map."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from core.sim.profiles import SENSOR_PROFILES

from .export_cmd import add_config_options, announce, chosen_config


def _floats(count: int, what: str):
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            values = ()
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return values
    return parse


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive whole number")
    return value


def _setting(text: str) -> tuple[str, Any]:
    import yaml

    path, sep, value = text.partition("=")
    if not sep or not path.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not PATH=VALUE (e.g. planner.k_nav=0.7)")
    try:
        return path.strip(), yaml.safe_load(value)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"{text!r}: the value is not valid YAML") from None


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sim` command."""
    parser = subparsers.add_parser(
        "sim", help="closed-loop trials in the grass-mud simulator; the paper's Table I",
        description="Drive the simulated Jackal with the engine from a start to a goal, several trials per "
                    "method (each with its own start jitter and sensor noise), print Table I beside the paper's "
                    "and write report.json and map.png to --out. --mode all runs the paper's four rows (G-Nav, "
                    "V-Nav facing the hill, V-Nav facing flat ground, VG-Nav). Progress goes to stderr; with "
                    "--json stdout holds one JSON object {\"trials\": [...], \"summary\": {...}, ...}.")
    parser.add_argument("--scenario", default="paper_hsg", help="start/goal scenario of the world (default: paper_hsg)")
    parser.add_argument("--start", type=_floats(3, "X,Y,YAW (m, m, rad)"), metavar="X,Y,YAW",
                        help="your own start pose (m, m, rad), replacing the scenario's")
    parser.add_argument("--goal", type=_floats(2, "X,Y (m)"), metavar="X,Y",
                        help="your own goal (m), replacing the scenario's")
    parser.add_argument("--mode", choices=("G", "V", "VG", "all"), default="all",
                        help="navigation mode, or all (default: all = the Table I rows)")
    parser.add_argument("--trials", type=_count, metavar="N", help="trials per method (default: the config's, 15)")
    parser.add_argument("--seed", type=int, metavar="S", help="base seed (default: the config's, 0)")
    parser.add_argument("--workers", type=_count, metavar="N",
                        help="parallel trial processes (default: the config's, 1)")
    add_config_options(parser, "our config YAML")
    parser.add_argument("--set", type=_setting, action="append", default=[], metavar="PATH=VALUE",
                        help="change one parameter, e.g. --set planner.k_nav=0.7 (repeatable)")
    parser.add_argument("--world", metavar="FILE",
                        help="a world file: ours (.yaml) or a Gazebo SDF world (.world, .sdf) (default: the grass-mud "
                             "world)")
    parser.add_argument("--model-path", action="append", default=[], metavar="DIRS",
                        help="folders (colon-separated, repeatable) holding the models a Gazebo world includes by "
                             "model://NAME; searched before GAZEBO_MODEL_PATH")
    parser.add_argument("--stand-ins", metavar="FILE",
                        help="YAML of primitive stand-ins for models or meshes that cannot be found, and of object "
                             "classes, tried before the shipped samples/worlds/gazebo_stand_ins.yaml")
    parser.add_argument("--sensors", choices=tuple(SENSOR_PROFILES),
                        help="sensor profile: ours (the config's) or reference_gazebo (the reference's simulated "
                             "VLP-16 to 6 m and 640 x 480, 87 x 58 deg camera to 8 m); default: each scenario's "
                             "own (`sensors:` in the world file, else ours); --config/--set still win")
    parser.add_argument("--describe", action="store_true",
                        help="print what the world holds (terrain, objects with class, shape, pose and size, models "
                             "left out and why) and exit; with --json as one JSON object")
    parser.add_argument("--no-scenario-settings", action="store_true",
                        help="ignore the settings the world's scenarios document for the paper's simulation (e.g. "
                             "paper_hsg's planner.k_nav = 0.7) and run the config alone; without this flag they apply "
                             "to every parameter that --config/--set leave at its reference default")
    parser.add_argument("--out", metavar="DIR", default="out/sim",
                        help="where report.json and map.png go (default: out/sim)")
    parser.add_argument("--record", metavar="DIR",
                        help="save the frames of the first trial to DIR/frames (our .npz) and DIR/bag (ROS 2)")
    parser.add_argument("--record-every", type=_count, default=5, metavar="K",
                        help="record every K-th planning frame (default: 5, i.e. 1 Hz at 5 Hz planning)")
    parser.add_argument("--trace", type=int, metavar="I",
                        help="rerun trial I (0-based) of the one --mode alone, exactly as in the full run, and print "
                             "why it entered mud: per mud entry the last --trace-last plans (pose, selected LNP, "
                             "strip score, cost, the mud on the ground along its direction) and a verdict; then its "
                             "spells of contact with obstacle faces and a verdict on its end (reached, pressed "
                             "against the face, shuttles along the face); with --json every plan's record, the "
                             "entries, the contact and the verdicts")
    parser.add_argument("--trace-last", type=_count, default=5, metavar="K",
                        help="plans shown before each mud entry (default: 5)")
    parser.add_argument("--profile", action="store_true",
                        help="print where the trials' wall time went (process and world start-up, sensor rendering, "
                             "physics, the engine's G-SGP, N-SGP, D-SGP, LNPs and cost), over all trials and per "
                             "trial; with --json as \"profile\": {\"total\": {part: s}, \"trials\": [...]}")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(func=run)


def _progress(result: Any, done: int, total: int) -> None:
    what = {"goal": f"goal in {result.time_s:.1f} s", "stuck": f"stuck after {result.time_s:.1f} s",
            "time limit": f"time limit ({result.time_s:.0f} s)"}[result.outcome]
    print(f"vgnav sim: [{done}/{total}] {result.row} #{result.index}: {what}, path {result.path_m:.1f} m, "
          f"mud {'yes' if result.mud else 'no'}, high slope {'yes' if result.high_slope else 'no'} "
          f"(engine {result.engine_ms:.0f} ms/plan)", file=sys.stderr, flush=True)


def _record(spec: Any, world: Any, config: Any, folder: Path, every: int) -> Any:
    from core.errors import SourceError
    from core.io import save_sequence, write_ros2_bag
    from core.sim.trials import recorded_trial

    if folder.exists() and any(folder.iterdir()):
        raise SourceError("the --record folder is not empty; choose a new one", path=str(folder))
    result, frames = recorded_trial(spec, world, config, every=every)
    save_sequence(frames, folder / "frames")
    write_ros2_bag(frames, folder / "bag")
    print(f"vgnav sim: recorded {len(frames)} frames of {spec.row} #{spec.index} to {folder}/frames and "
          f"{folder}/bag", file=sys.stderr)
    return result


def _trace(args: argparse.Namespace, specs: list[Any], world: Any, config: Any, config_name: str) -> int:
    from core.sim.trace import format_trace, pick_spec, trace_trial

    spec = pick_spec(specs, args.trace)
    announce(args, config_name)
    print(f"vgnav sim: tracing {spec.row} #{spec.index} (seed {spec.seed})", file=sys.stderr, flush=True)
    trace = trace_trial(spec, world, config)
    if args.json:
        json.dump(trace.to_dict(), sys.stdout)
        sys.stdout.write("\n")
    else:
        print(format_trace(trace, last=args.trace_last))
    return 0


def _profiles(results: list[Any]) -> dict[str, Any]:
    from core.sim.profile import total

    return {"total": total(r.profile for r in results).to_dict(), "trials": [r.profile for r in results]}


def _print_profiles(profiles: dict[str, Any], results: list[Any]) -> None:
    from core.sim.profile import format_profile

    plans = sum(r.plans for r in results)
    print(format_profile(profiles["total"], plans=plans, title=f"profile of {len(results)} trial(s)"))
    if len(results) > 1:
        for r, parts in zip(results, profiles["trials"], strict=True):
            print(format_profile(parts, plans=r.plans, title=f"  {r.row} #{r.index}"))


def _describe(world: Any, *, as_json: bool) -> int:
    from core.sim.describe import describe_world

    data = describe_world(world)
    if as_json:
        json.dump(data, sys.stdout)
        sys.stdout.write("\n")
        return 0
    terrain = data["terrain"]
    print(f"terrain: {terrain['kind']} over x, y in {terrain['bounds_m']} m")
    for item in data["objects"]:
        pose = ", ".join(f"{v:.3f}" for v in item["pose"])
        print(f"  {item['class']:<9} {item['shape']:<9} {item['name']} at ({pose}) size {item['size']}")
    for item in data["skipped"]:
        print(f"  left out: {item['name']}: {item['why']}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the trials, print Table I (or JSON), write the report and the map; exit 0."""
    from core.config import diff_from_defaults, with_changes
    from core.sim.profiles import sensor_profile
    from core.sim.report import report_data, write_json, write_map
    from core.sim.table import claims, format_table, summarize
    from core.sim.trials import run_trials, trial_specs
    from core.sim.world import load_world

    config, config_name = chosen_config(args)
    profile = {k: v for k, v in sensor_profile(args.sensors or "ours").items() if k not in diff_from_defaults(config)}
    config = with_changes(config, profile) if profile else config
    if args.set:
        config = with_changes(config, dict(args.set))
    user_paths = set(diff_from_defaults(config)) | {path for path, _ in args.set}   # these beat scenario settings
    if args.sensors:   # the profile asked for replaces the scenario's whole
        user_paths |= {path for changes in SENSOR_PROFILES.values() for path in changes}
    changes = {f"sim.{k}": v for k, v in (("trials", args.trials), ("seed", args.seed), ("workers", args.workers))
               if v is not None}
    config = with_changes(config, changes) if changes else config
    world = load_world(args.world, model_path=tuple(args.model_path), stand_ins=args.stand_ins,
                       warn=lambda line: print(f"vgnav sim: warning: {line}", file=sys.stderr))
    if args.describe:
        return _describe(world, as_json=args.json)
    specs = trial_specs(world, mode=args.mode, scenario=args.scenario, trials=config.sim.trials,
                        seed=config.sim.seed, start=args.start, goal=args.goal,
                        settings=not args.no_scenario_settings, keep=user_paths)
    if args.trace is not None:
        return _trace(args, specs, world, config, config_name)
    announce(args, config_name)
    started = time.perf_counter()
    print(f"vgnav sim: {len(specs)} trials ({', '.join(dict.fromkeys(s.row for s in specs))}) on "
          f"{config.sim.workers} worker(s)", file=sys.stderr, flush=True)
    first = _record(specs[0], world, config, Path(args.record), args.record_every) if args.record else None
    rest = specs[1:] if first is not None else specs
    if first is not None:
        _progress(first, 1, len(specs))
    results = run_trials(rest, world, config, workers=config.sim.workers,
                         progress=lambda r, d, t: _progress(r, d + (first is not None), len(specs)))
    results = ([first] if first is not None else []) + results
    wall = time.perf_counter() - started
    summary = summarize(results)
    checked = claims(summary, results)
    out = Path(args.out)
    data = report_data(results, summary, checked, world, config, extra={"wall_s": wall})
    report = write_json(data, out / "report.json")
    figure = write_map(world, results, out / "map.png")
    profiles = _profiles(results) if args.profile else None
    if args.json:
        keys = ("row", "mode", "scenario", "index", "success", "outcome", "path_m", "time_s", "max_speed_mps",
                "mud", "high_slope", "stuck")
        data = {"trials": [{k: getattr(r, k) for k in keys} for r in results], "summary": summary,
                "claims": checked, "wall_s": wall, "report": str(report), "map": str(figure)}
        if profiles is not None:
            data["profile"] = profiles
        json.dump(data, sys.stdout)
        sys.stdout.write("\n")
        return 0
    if profiles is not None:
        _print_profiles(profiles, results)
        print()
    print(format_table(summary, world))
    print()
    for claim in checked:
        where = f" [{claim['row']}]" if ":" in claim["row"] else ""      # a world's own scenario
        print(f"{'holds' if claim['holds'] else 'FAILS'}: {claim['claim']}{where} ({claim['count']}/"
              f"{claim['trials']}, needs {claim['needed']})")
    print(f"\n{len(results)} trials in {wall:.0f} s wall; report {report}, map {figure}")
    return 0
