#!/usr/bin/env python3
"""Sim-to-sim transfer check: the same exported policy's success per condition in flightschool
(`flightschool robustness ... --out DIR`, its `robustness.json`) and in the independent NumPy
model (`fly.py --json FILE`) must agree within a tolerance, condition by condition.

    python3 tests/sim2sim/compare.py --robustness DIR/robustness.json --fly fly.json \
        [--tolerance 0.15] [--min-success 0.0]

Prints one row per shared condition and exits 1 when any pair differs by more than the
tolerance (or either is under --min-success), 2 on bad input. Both sides fly 100 held-out episodes
per condition by default, so a ±0.15 tolerance is about three binomial standard deviations at a
50% success rate.
"""

import argparse
import json
import sys

# flightschool condition name -> fly.py condition name (the single perturbations both run).
PAIRS = {
    "nominal": "nominal",
    "mass x0.8": "mass0.8",
    "mass x1.2": "mass1.2",
    "thrust x0.8": "thrust0.8",
    "thrust x1.2": "thrust1.2",
    "latency 1 step": "latency1",
    "motor lag 0.05 s": "lag0.05",
    "sensor noise": "noise",
    "wind 5%": "wind0.05",
}


def load(path, what):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        print(f"{path}: cannot read the {what} JSON: {e}", file=sys.stderr)
        sys.exit(2)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robustness", required=True, help="robustness.json of flightschool")
    ap.add_argument("--fly", required=True, help="the JSON fly.py wrote")
    ap.add_argument("--tolerance", type=float, default=0.15)
    ap.add_argument("--min-success", type=float, default=0.0)
    args = ap.parse_args()
    ours = load(args.robustness, "robustness")
    theirs = load(args.fly, "fly.py")
    first = ours["sources"][0]["label"]
    fs = {r["condition"]: r for r in ours["results"] if r["source"] == first}
    rows = theirs["flights"][0]["results"]
    npm = {r["condition"]: r for r in rows}
    bad = []
    print(f"{'condition':<18} {'flightschool':>12} {'numpy model':>12} {'difference':>10}")
    for name, other in PAIRS.items():
        if name not in fs or other not in npm:
            continue
        a, b = fs[name]["success_rate"], npm[other]["success"]
        flag = ""
        if abs(a - b) > args.tolerance:
            flag = "  (differs)"
            bad.append(name)
        if min(a, b) < args.min_success:
            flag += "  (under the minimum)"
            bad.append(name)
        print(f"{name:<18} {100 * a:11.1f}% {100 * b:11.1f}% {100 * (b - a):+9.1f}{flag}")
    if not any(n in fs and PAIRS[n] in npm for n in PAIRS):
        print("no condition is in both files", file=sys.stderr)
        sys.exit(2)
    if bad:
        print(f"sim-to-sim: {len(set(bad))} condition(s) fail: {', '.join(sorted(set(bad)))}",
              file=sys.stderr)
        sys.exit(1)
    print("sim-to-sim: every shared condition agrees")


if __name__ == "__main__":
    main()
