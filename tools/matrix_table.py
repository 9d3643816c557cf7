#!/usr/bin/env python3
"""Markdown tables of the JSON summaries that tools/eval_matrix.sh writes (one per configuration).

usage: tools/matrix_table.py DIR
"""
import json
import pathlib
import sys


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    rows = []
    for path in sorted(pathlib.Path(sys.argv[1]).glob("*.json")):
        try:
            summary = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            print(f"{path}: not a JSON summary ({error})", file=sys.stderr)
            return 1
        rows.append((path.stem, summary))
    print("| profile | execution | space | agent | tasks | success (95% CI) | drops | timeouts | "
          "mean actions (successes) | efficiency (episode std) | across repeats: success, "
          "efficiency (std) | decision p95 ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, s in rows:
        profile, execution, space, planner = name.split("-")
        lo, hi = s["success_rate_ci95"]
        r = s["repeats"]
        print(f"| {profile} | {execution} | {space} | {'RHP' if planner == 'rhp' else 'policy'} "
              f"| {s['tasks']} | {100 * s['success_rate']:.1f}% ({100 * lo:.1f}-{100 * hi:.1f}) "
              f"| {s['drops']} | {s['timeouts']} | {s['mean_actions_success']:.2f} "
              f"| {s['action_efficiency_mean']:.3f} ± {s['action_efficiency_std']:.3f} "
              f"| {100 * r['success_rate_mean']:.1f} ± {100 * r['success_rate_std']:.1f}%, "
              f"{r['action_efficiency_mean_mean']:.3f} ± {r['action_efficiency_mean_std']:.3f} "
              f"| {s['decision_ms_p95']:.1f} |")
    print()
    print("By object count (success %, mean actions per success, efficiency):")
    print()
    print("| configuration | 1 object | 2 objects | 3 objects | 4 objects | 5 objects |")
    print("|---|---|---|---|---|---|")
    for name, s in rows:
        cells = {b["objects"]: b for b in s["by_objects"]}
        out = []
        for n in (1, 2, 3, 4, 5):
            b = cells.get(n)
            out.append("-" if b is None else
                       f"{100 * b['success_rate']:.0f}%, {b['mean_actions']:.1f}, "
                       f"{b['action_efficiency_mean']:.3f}")
        print(f"| {name} | " + " | ".join(out) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
