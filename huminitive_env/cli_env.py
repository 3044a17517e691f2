"""``huminitive`` subcommands for the pick-place environment: baseline and demo."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["register", "format_summary_table"]

SUMMARY_COLUMNS = (
    ("success_rate", "success rate", "{:.0%}"),
    ("broken", "broken", "{:d}"),
    ("bruised", "bruised", "{:d}"),
    ("cycle_time_s", "cycle time [s]", "{:.2f}"),
    ("peak_contact_force_n", "peak contact force [N]", "{:.2f}"),
    ("placement_error_m", "placement error [mm]", None),
)


def _int_at_least(minimum: int, what: str):
    """argparse type: a whole number >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from exc
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{what} must be >= {minimum}, got {v}")
        return v

    return parse


TASKS = {
    "pick-place": ("Huminitive-PickPlace-v0", "huminitive_env.baseline.PIDBaselinePolicy"),
    "pick-rotate-place": ("Huminitive-PickRotatePlace-v0", "huminitive_env.baseline_rotate.RotateBaselinePolicy"),
}
"""Tasks of ``huminitive baseline --task``: environment id and scripted baseline policy class."""

_seed = _int_at_least(0, "seeds")
_positive_int = _int_at_least(1, "the number")


def _json_safe(obj):
    """NaN (a mean over no successful episode) as JSON null."""
    if isinstance(obj, float) and obj != obj:
        return None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_json_safe(v) for v in obj]
    return obj


def format_summary_table(summaries: dict[str, dict]) -> str:
    """Markdown table, one row per object, of :func:`huminitive_env.evaluation.summarize` dicts."""
    head = "| object | episodes | " + " | ".join(c[1] for c in SUMMARY_COLUMNS) + " |"
    lines = [head, "|" + "---|" * (2 + len(SUMMARY_COLUMNS))]
    for obj, s in summaries.items():
        cells = []
        for key, _, fmt in SUMMARY_COLUMNS:
            v = s[key]
            if key == "placement_error_m":
                cells.append(f"{1e3 * v:.1f} +- {1e3 * s['placement_error_m_ci95']:.1f}")
            elif key in ("cycle_time_s", "peak_contact_force_n"):
                cells.append(f"{fmt.format(v)} +- {s[key + '_ci95']:.2f}")
            elif key == "success_rate":
                lo, hi = s["success_rate_ci95"]
                cells.append(f"{v:.0%} [{lo:.0%}, {hi:.0%}]")
            else:
                cells.append(fmt.format(v))
        lines.append(f"| {obj} | {s['episodes']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("baseline", help="Run the PID baseline policy on seeded episodes and summarise.",
                       description="Runs the scripted Fig. 8 cycle (IK waypoints tracked by the paper's PID) on "
                                   "Huminitive-PickPlace-v0; episode i uses seed S+i. Means are +- 95 % CI "
                                   "(Student t); cycle time and placement error over successful episodes.")
    p.add_argument("--object", choices=("egg", "tomato"), default="egg", help="object to move (default egg)")
    p.add_argument("--task", choices=tuple(TASKS), default="pick-place",
                   help="pick-place (Huminitive-PickPlace-v0, default) or pick-rotate-place "
                        "(Huminitive-PickRotatePlace-v0: the scripted baseline turns the object in the grasp)")
    p.add_argument("--episodes", type=_positive_int, default=20, help="number of episodes (default 20)")
    p.add_argument("--seed", type=_seed, default=0, help="seed of the first episode (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object (null where no episode succeeded)")
    p.set_defaults(func=_cmd_baseline)

    p = sub.add_parser("demo", help="The README demo: baseline on egg and tomato, summary table, plots, frame strip.",
                       description="Runs the PID baseline on the egg and the tomato, prints the summary table and "
                                   "writes plots (joint friction torques, control torques, end-effector path, grip "
                                   "force) and a rendered frame strip of one episode to --out.")
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder (default runs/demo)")
    p.add_argument("--episodes", type=_positive_int, default=10, help="episodes per object (default 10)")
    p.add_argument("--seed", type=_seed, default=0, help="seed of the first episode (default 0)")
    p.add_argument("--no-render", action="store_true", help="skip the rendered frame strip")
    p.set_defaults(func=_cmd_demo)


def _cmd_baseline(args) -> int:
    import importlib

    from huminitive_env.evaluation import run_episodes, summarize

    env_id, policy_path = TASKS[args.task]
    module, name = policy_path.rsplit(".", 1)
    policy = getattr(importlib.import_module(module), name)
    results = run_episodes(policy, args.episodes, args.seed, env_kwargs={"object": args.object}, env_id=env_id)
    s = summarize(results)
    if args.json:
        print(json.dumps(_json_safe({"env_id": env_id, "object": args.object, "seed": args.seed, **s}), indent=2,
                         allow_nan=False))
    else:
        print(format_summary_table({args.object: s}))
        if "turn_error_rad" in s:
            print(f"\n|turn error| at the end: {s['turn_error_rad']:.4f} +- {s['turn_error_rad_ci95']:.4f} rad "
                  f"(max {s['turn_error_rad_max']:.4f} rad)")
    return 0


def _cmd_demo(args) -> int:
    from huminitive_env.demo import run_pickplace_demo

    run_pickplace_demo(args.out, episodes=args.episodes, seed=args.seed, render=not args.no_render)
    return 0
