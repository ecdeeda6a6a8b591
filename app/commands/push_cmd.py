"""`vgnav push --to ws://HOST:8765`: send the config's changes to a running node over the Foxglove WebSocket
protocol (foxglove_bridge's parameters), and read them back."""

from __future__ import annotations

import argparse
import json
import sys

from app.commands.export_cmd import add_config_options, chosen_config


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `push` command."""
    parser = subparsers.add_parser(
        "push", help="send the config to a running node (Foxglove WebSocket parameters)",
        description="Read the node's parameters from the robot's Foxglove WebSocket server (foxglove_bridge), "
                    "compare them with the config (the keys of `vgnav export`: ROS 2 names NODE.KEY, ROS 1 "
                    "parameter-server names /KEY), send only those that differ, read them back and say which were "
                    "accepted, refused or already equal. --dry-run only compares. Exit status 1 when the robot "
                    "refused a parameter.")
    parser.add_argument("--to", required=True, metavar="URL", help="ws:// or wss:// URL of the robot's server")
    parser.add_argument("--node", metavar="NAME",
                        help="ROS 2 node (default vg_nav) or ROS 1 namespace of the parameters (default: the root, "
                             "where the reference node reads them)")
    add_config_options(parser, "our config YAML to send")
    parser.add_argument("--dry-run", action="store_true", help="compare only: send nothing")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(func=run)


def _print_text(plan: dict, *, sent: bool) -> None:
    out = sys.stdout.write
    counts = ", ".join(f"{n} {k}" for k, n in sorted(plan["counts"].items()))
    out(f"{plan['url']}: ROS {plan['ros']} node, {len(plan['changes'])} parameters: {counts}\n")
    for change in plan["changes"]:
        if change["outcome"] != "unchanged":
            out(f"  {change['name']:<36} robot {change['robot']!r:<10} config {change['ours']!r:<10} "
                f"{change['outcome']}\n")
    for note in plan["notes"]:
        out(f"note: {note}\n")
    if not sent:
        out("dry run: nothing was sent\n")


def run(args: argparse.Namespace) -> int:
    """Connect, compare, send unless --dry-run, read back; 1 when a parameter was refused."""
    from core.io.foxglove.client import FoxgloveClient
    from core.io.foxglove.params import read_plan, send_plan

    config, what = chosen_config(args)
    print(f"vgnav push: config: {what}", file=sys.stderr)
    client = FoxgloveClient(args.to)
    try:
        client.start()
        plan = read_plan(client, config, node=args.node)
        if not args.dry_run:
            plan = send_plan(client, plan)
    finally:
        client.close()
    report = plan.as_dict()
    if args.json:
        print(json.dumps({**report, "dry_run": bool(args.dry_run), "config": what}))
    else:
        _print_text(report, sent=not args.dry_run)
    return 1 if report["counts"].get("refused") else 0
