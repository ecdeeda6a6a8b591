"""The reference preset's strip scores against an independent GPflow re-implementation of the node, at one plan.

Reruns a traced sim trial (by default VG-Nav trial 0 on the reference's mud12 SDF world with its sensors, as
`vgnav sim --trace 0` runs it), takes the plan whose target the robot tracked when it first entered mud (or
--plan K), and hands that plan's camera inputs (the organized cloud in the optical frame, the navigability image
of the frame's labels, both full size) to `benchmarks/node_visual_gpflow.py` in the GPflow venv. Prints, per
in-FoV LNP of the engine's VG-LNPs, both strip scores and their difference, then the largest difference
(issue 22 asks <= 0.25 rows); with --json one JSON object instead.

    python benchmarks/node_strips.py [--world FILE] [--plan K] [--gpflow .venv-gpflow/bin/python] [--json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))            # this checkout's engine, not an installed one
# the shared folder beside the checkout (or beside the folder of a worktree, as /work/wt/NAME)
SHARED = next((p / "shared" for p in (ROOT.parent, ROOT.parent.parent) if (p / "shared").is_dir()), ROOT / "shared")
WORLD = SHARED / "worlds" / "grass_mud" / "gazebo" / "postoffice_with_mud12.world"
GPFLOW = ROOT / ".venv-gpflow" / "bin" / "python"


def plan_result(world_file: Path, *, sensors: str, trial: int, plan: int | None, preset: str):
    """(plan index, its FrameResult, the trace's first mud entry or None) for VG trial `trial` of the world."""
    from core.config import diff_from_defaults, with_changes
    from core.presets import preset_config
    from core.sim.profiles import sensor_profile
    from core.sim.trace import mud_entries, pick_spec, plan_record
    from core.sim.trials import run_trial, trial_specs, trial_threads
    from core.sim.world import load_world

    world = load_world(str(world_file))
    profile = sensor_profile(sensors)                 # as `vgnav sim --preset P --sensors S --mode VG --trace I`
    config = with_changes(preset_config(preset), profile)
    keep = set(diff_from_defaults(config)) | set(profile)
    specs = trial_specs(world, mode="VG", scenario="paper_hsg", trials=config.sim.trials, seed=config.sim.seed,
                        keep=keep)
    spec = pick_spec(specs, trial)
    results: dict = {}
    with trial_threads(config, 1) as cfg:
        run = run_trial(spec, world, cfg, on_result=lambda i, r: results.__setitem__(i, r))
    entry = None
    if plan is None:
        records = [plan_record(i, results[i], world) for i in sorted(results)]
        entries = mud_entries(run.trajectory, records, world)
        if not entries or entries[0].held_plan is None:
            raise SystemExit(f"trial {trial} entered no mud while tracking a plan: pass --plan K")
        entry, plan = entries[0], entries[0].held_plan
    return plan, results[plan], entry


def node_inputs(result, path: Path) -> None:
    """Write the plan's camera cloud (optical frame) and navigability image (labels -> 0 / 255) to `path`."""
    import numpy as np

    frame, cfg = result.frame, result.config
    wanted = [i for i, name in enumerate(frame.class_names) if name in cfg.visual.segmenter.navigable_classes]
    nav = np.where(np.isin(frame.labels, wanted), 255, 0).astype(np.uint8)
    np.savez(path, cloud=frame.camera_cloud(), nav=nav)


def compare(result, node: dict) -> list[dict]:
    """Per in-FoV VG-LNP: its azimuth, the engine's strip score and columns and the node's for the same azimuth."""
    import numpy as np

    lnps = result.vg_lnps
    by_azimuth = {round(s["azimuth"], 4): s for s in node["strips"]}
    rows = []
    for i in np.flatnonzero(lnps.in_fov):
        theirs = by_azimuth[round(float(lnps.azimuth[i]), 4)]
        rows.append({"index": int(i), "azimuth": float(lnps.azimuth[i]), "ours": float(lnps.nav_score[i]),
                     "node": theirs["score"], "ours_columns": lnps.strip_columns[i].tolist(),
                     "node_columns": theirs["columns"], "difference": abs(float(lnps.nav_score[i]) - theirs["score"]),
                     "selected": result.selected.kind == "lnp" and result.selected.index == int(i)})
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the trial, both procedures on the plan's camera inputs, print the scores; exit 1 past --tolerance."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", type=Path, default=WORLD, help=f"the world (default: {WORLD.name})")
    parser.add_argument("--sensors", default="reference_gazebo", help="sensor profile (default: reference_gazebo)")
    parser.add_argument("--trial", type=int, default=0, help="VG-Nav trial index (default: 0)")
    parser.add_argument("--plan", type=int, help="plan index (default: the one held at the first mud entry)")
    parser.add_argument("--preset", default="reference", help="the engine's preset (default: reference)")
    parser.add_argument("--gpflow", type=Path, default=GPFLOW, help=f"Python with GPflow (default: {GPFLOW})")
    parser.add_argument("--tolerance", type=float, default=0.25, help="largest difference allowed (rows)")
    parser.add_argument("--save", type=Path, metavar="DIR", help="also save the plan's frame to DIR (our .npz)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    plan, result, entry = plan_result(args.world, sensors=args.sensors, trial=args.trial, plan=args.plan,
                                      preset=args.preset)
    if args.save:
        from core.io import save_sequence

        save_sequence([result.frame], args.save)
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "inputs.npz"
        node_inputs(result, inputs)
        out = subprocess.run([str(args.gpflow), str(ROOT / "benchmarks" / "node_visual_gpflow.py"), str(inputs)],
                             capture_output=True, text=True, check=True)
    node = json.loads(out.stdout.strip().splitlines()[-1])
    rows = compare(result, node)
    worst = max((r["difference"] for r in rows), default=0.0)
    summary = {"world": args.world.name, "trial": args.trial, "plan": plan, "preset": args.preset,
               "mud_entry": None if entry is None else {"time_s": entry.time_s, "x_m": entry.x_m, "y_m": entry.y_m,
                                                         "category": entry.category},
               "engine_n": int(result.n_gp.num_data), "engine_m": int(result.n_gp.num_inducing),
               "node_n": node["n"], "node_m": node["m"], "node_mean_max": node["mean_max"],
               "engine_mean_max": float(result.n_grid.mean.max()), "lnps": rows, "max_difference": worst,
               "tolerance": args.tolerance}
    if args.json:
        print(json.dumps(summary))
    else:
        where = "" if entry is None else f" (held when the base entered mud at {entry.time_s:.1f} s, " \
                                         f"({entry.x_m:.2f}, {entry.y_m:.2f}) m: {entry.category})"
        print(f"{args.world.name}, VG trial {args.trial}, plan {plan}{where}; preset {args.preset}")
        print(f"N-SGP data: engine n = {summary['engine_n']}, M = {summary['engine_m']}; node n = {node['n']}, "
              f"M = {node['m']}; grid mean max engine {summary['engine_mean_max']:.1f}, node {node['mean_max']:.1f}")
        print(f"{'LNP':>4} {'a (rad)':>8} {'engine':>7} {'node':>7} {'diff':>6}  columns")
        for r in rows:
            mark = "  <- selected" if r["selected"] else ""
            print(f"{r['index']:>4} {r['azimuth']:+8.4f} {r['ours']:7.2f} {r['node']:7.2f} {r['difference']:6.2f}  "
                  f"{r['ours_columns']} / {r['node_columns']}{mark}")
        print(f"max difference {worst:.2f} rows (tolerance {args.tolerance})")
    return 0 if worst <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
