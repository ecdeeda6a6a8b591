"""`vgnav tune`: search config parameters against closed-loop sim trials with Optuna; read a study; its best config."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .preset_opt import add_preset_option, with_preset
from .sim_cmd import _setting

SAMPLERS = ("grid", "random", "tpe")        # literal so that --help imports no engine code (tests check them)
OBJECTIVES = ("success", "pareto")
DEFAULT_SCENARIO = "mud_behind"            # core.sim.world.STUDY_SCENARIO (samples/worlds/mud_detour.yaml)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `tune` command."""
    parser = subparsers.add_parser(
        "tune", help="tune parameters against closed-loop sim trials (Optuna; local processes or Ray)",
        description="Run a study: --budget configurations of the --param values, each over --seeds sim trials "
                    "per --scenario, scored by success (reached the goal without mud or high slope; ties broken "
                    "by the shorter path) or as a Pareto front of success, mud, slope and path. The study lives "
                    "in --storage (default: tune.db in the state dir); the same command again resumes it. "
                    "Progress goes to stderr; with --json stdout holds {\"study\", \"storage\", "
                    "\"configurations\": [...], \"best\": {...}}. --show reads a study without running it. "
                    "See docs/tune.md.")
    parser.add_argument("--scenario", action="append", default=[], metavar="NAME",
                        help=f"a start/goal scenario of the world (repeatable; default: {DEFAULT_SCENARIO}, where "
                             "G-Nav's straight path crosses mud the camera sees and a way round exists)")
    parser.add_argument("--world", metavar="FILE", help="a world file (default: the shipped world holding the first "
                                                        "scenario: mud_detour.yaml, or grass_mud.yaml for paper_hsg, "
                                                        "paper_flat and mud_lobe)")
    parser.add_argument("--mode", choices=("G", "V", "VG"), default="VG", help="navigation mode (default: VG)")
    parser.add_argument("--param", action="append", default=[], metavar="SPEC",
                        help="a searched parameter: PATH=LOW:HIGH, PATH=LOW:HIGH:log or PATH=a,b,c (repeatable), "
                             "e.g. planner.k_nav=0.5:0.9; ranges must lie in the parameter's own")
    parser.add_argument("--budget", type=int, default=20, metavar="N",
                        help="configurations to run in all, resumed runs included (default: 20)")
    parser.add_argument("--seeds", type=int, default=3, metavar="K",
                        help="trials per configuration and scenario, seeds (seed, 0..K-1) (default: 3)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="base seed of trials and sampler (default 0)")
    parser.add_argument("--sampler", choices=SAMPLERS, default="tpe",
                        help="grid (every combination of list values), random or tpe (default: tpe)")
    parser.add_argument("--objectives", choices=OBJECTIVES, default="success",
                        help="success: one score (success rate, path breaks ties); pareto: success, mud, slope, "
                             "path (default: success)")
    parser.add_argument("--workers", type=int, metavar="W",
                        help="configurations run at once: local processes (default: the usable cores), or Ray "
                             "tasks with --ray (default: the cluster's CPUs)")
    parser.add_argument("--ray", metavar="auto|ADDRESS",
                        help="run each configuration as a Ray task on an existing cluster (auto: the one `ray start` "
                             "runs here); needs pip install \".[ray]\"")
    parser.add_argument("--storage", metavar="URL",
                        help="Optuna storage URL, e.g. sqlite:////path/tune.db or postgresql://host/db (default: "
                             "sqlite in the state dir)")
    parser.add_argument("--state-dir", metavar="DIR", help="where the default storage tune.db lives (default: the "
                                                          "workbench's state dir)")
    parser.add_argument("--study", metavar="NAME",
                        help="study name (default: mode, scenarios and a hash of the definition)")
    parser.add_argument("--config", metavar="FILE", help="our config YAML the values are set in (default: reference "
                                                         "defaults)")
    add_preset_option(parser)
    parser.add_argument("--set", type=_setting, action="append", default=[], metavar="PATH=VALUE",
                        help="change one base parameter, e.g. --set sim.time_limit_s=60 (repeatable)")
    parser.add_argument("--show", action="store_true", help="read the study (--study) and print it, or without "
                                                         "--study list the studies in the storage; run nothing")
    parser.add_argument("--best-config", action="store_true",
                        help="write the best configuration as our config YAML to -o (then vgnav export --config)")
    parser.add_argument("-o", "--output", metavar="FILE", help="where --best-config writes")
    parser.add_argument("--json", action="store_true", help="print the study as one JSON object on stdout")
    parser.set_defaults(func=run)


def _storage(args: argparse.Namespace) -> str:
    from app.state_dir import default_state_dir
    from core.tune import default_storage

    return args.storage or default_storage(Path(args.state_dir) if args.state_dir else default_state_dir())


def _line(text: str) -> None:
    print(f"vgnav tune: {text}", file=sys.stderr, flush=True)


def _metrics_text(row: dict[str, Any]) -> str:
    path = "-" if row["path_m"] is None else f"{row['path_m']:.1f} m"
    return (f"success {row['success_rate']:.2f}, mud {row['mud_rate']:.2f}, slope {row['slope_rate']:.2f}, "
            f"path {path}")


def _progress(p: Any) -> None:
    what = f"failed: {p.error}" if p.metrics is None else _metrics_text(p.metrics.to_dict())
    best = f"best #{p.best['number']} ({_metrics_text(p.best)})" if p.best else "no best yet"
    _line(f"[{p.done}/{p.budget}] #{p.number} {what} | {best} | {p.trials_per_min:.1f} trials/min")


def _params_text(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def _print(report: dict[str, Any], errors: dict[int, str], front: list[int] | None) -> None:
    from core.tune import Metrics, rank_key

    print(f"study {report['study']} in {report['storage']}: {len(report['configurations'])} configurations")
    done = [r for r in report["configurations"] if r["state"] == "complete"]

    def key(row: dict[str, Any]) -> Any:
        return rank_key(Metrics(trials=1, **{k: row[k] for k in ("success_rate", "mud_rate", "slope_rate",
                                                                  "path_m")}))

    for row in sorted(done, key=key)[:10]:
        print(f"  #{row['number']:<4} {_metrics_text(row)}  {_params_text(row['params'])}")
    for row in report["configurations"]:
        if row["state"] != "complete":
            why = f": {errors[row['number']]}" if row["number"] in errors else ""
            print(f"  #{row['number']:<4} {row['state']}{why}  {_params_text(row['params'])}")
    best = report["best"]
    print(f"best: #{best['number']} {_metrics_text(best)}  {_params_text(best['params'])}" if best else
          "best: none completed yet")
    if front is not None:
        print(f"Pareto front: {', '.join(f'#{n}' for n in sorted(front)) or 'none yet'}")


def _finish(args: argparse.Namespace, study: Any, definition: Any, storage: str) -> int:
    from core.config import save_config
    from core.tune import best_config, errors, study_report

    report = study_report(study, storage)
    if args.best_config:
        save_config(best_config(study, definition, storage), args.output)
        _line(f"wrote the best configuration to {args.output} (then: vgnav export --config {args.output} ...)")
    if args.json:
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        front = [t.number for t in study.best_trials] if definition.objectives == "pareto" else None
        _print(report, errors(study), front)
    return 0


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the study, or with --show read it; print it; exit 0 (2 on bad input)."""
    from core.errors import ConfigError

    if args.best_config and not args.output:
        raise ConfigError("--best-config needs -o FILE")
    if args.show:
        from core.tune import load_study

        storage = _storage(args)
        if not args.study:
            if args.best_config:
                raise ConfigError("--best-config needs --study NAME (vgnav tune --show lists the studies)")
            return _list(storage, as_json=args.json)
        study, definition = load_study(storage, args.study)
        return _finish(args, study, definition, storage)
    return _run_study(args)


def _list(storage: str, *, as_json: bool) -> int:
    """Print the studies the storage holds (vgnav tune --show without --study)."""
    from core.tune import list_studies

    listed = list_studies(storage)
    if as_json:
        json.dump(listed, sys.stdout)
        sys.stdout.write("\n")
        return 0
    studies = listed["studies"]
    print(f"{listed['storage']}: {len(studies)} {'study' if len(studies) == 1 else 'studies'}")
    for row in studies:
        best = f"best #{row['best']['number']} ({_metrics_text(row['best'])})" if row["best"] else "none complete"
        print(f"  {row['study']}  {row['mode']} on {'+'.join(row['scenarios'])}: {row['complete']}/"
              f"{row['configurations']} configurations complete, {best}")
    if studies:
        print("vgnav tune --show --study NAME shows one")
    return 0


def _run_study(args: argparse.Namespace) -> int:
    from core.config import Config, load_config, with_changes
    from core.sim.world import load_world, shipped_world_for, world_record
    from core.tune import StudyDefinition, StudyRun, import_ray, make_executor, parse_space

    if args.ray:
        import_ray()                        # without Ray, say how to install it before a study is made
    config = with_preset(load_config(args.config) if args.config else Config(), args)
    if args.set:
        config = with_changes(config, dict(args.set))
    scenarios = tuple(args.scenario or [DEFAULT_SCENARIO])
    world_file = Path(args.world).resolve() if args.world else shipped_world_for(scenarios[0])
    definition = StudyDefinition(scenarios=scenarios, mode=args.mode, space=parse_space(args.param), seeds=args.seeds,
                                 config=config, sampler=args.sampler, objectives=args.objectives, seed=args.seed,
                                 world=world_record(world_file))
    world = load_world(world_file, warn=lambda line: _line(f"warning: {line}"))
    storage = _storage(args)
    executor = make_executor(workers=args.workers, ray_address=args.ray)   # before the study: no empty one is left
    try:
        study_run = StudyRun(definition, world, storage=storage, budget=args.budget, name=args.study)
    except BaseException:
        executor.close(cancel=True)
        raise
    trials = len(definition.scenarios) * definition.seeds
    _line(f"study {study_run.name} in {study_run.storage_url}: {study_run.finished()}/{study_run.budget} "
          f"configurations done, {trials} trials each, {executor.slots} at once "
          f"({'Ray ' + args.ray if args.ray else 'local processes'})")
    for note in study_run.notes:
        _line(note)
    shown = len(study_run.notes)
    study_run.run(executor, progress=_progress)
    for note in study_run.notes[shown:]:
        _line(note)
    return _finish(args, study_run.study, definition, storage)
