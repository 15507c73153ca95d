#!/usr/bin/env python3
"""Env steps and wall time to 95% held-out success, per cell of a finished sweep.

Reads every run's metrics.csv in SWEEP_DIR/runs and takes, per run, the first evaluation at or
above 95% (so the resolution is the sweep's train.eval_every); prints a Markdown table with
mean ± std over seeds and the 95% interval mean ± t(0.975, n−1)·std/√n.

Usage: python3 benches/steps_to_95.py checkpoints/sweep-hover3d-algos
"""
import csv, sys, math, os, collections
root = sys.argv[1]
cells = collections.defaultdict(list)
for run in sorted(os.listdir(f"{root}/runs")):
    cell, seed = run.rsplit("_s", 1)
    rows = list(csv.DictReader(open(f"{root}/runs/{run}/metrics.csv")))
    hit = next((r for r in rows if r["eval_success_rate"] and float(r["eval_success_rate"]) >= 0.95), None)
    final = rows[-1]
    cells[cell].append((int(seed), hit and int(hit["env_steps"]), hit and float(hit["wall_s"]), float(final["wall_s"]), float(final["eval_success_rate"])))
def ci(v):
    n = len(v); m = sum(v)/n
    if n < 2: return m, 0, m, m
    sd = math.sqrt(sum((x-m)**2 for x in v)/(n-1)); t = {2:12.706,3:4.303,4:3.182,5:2.776}[n]
    h = t*sd/math.sqrt(n); return m, sd, m-h, m+h
print("| config | seeds at 95% | env steps to 95%: mean ± std | 95% interval | wall s to 95% (one thread) | 95% interval | per seed (k steps) |")
print("|---|---:|---:|---|---:|---|---|")
for cell, v in cells.items():
    got = [x for x in v if x[1] is not None]
    steps = [x[1] for x in got]; walls = [x[2] for x in got]
    per = ", ".join(f"{x[1]/1000:.0f}" if x[1] else "—" for x in sorted(v))
    if steps:
        m, sd, lo, hi = ci(steps); wm, wsd, wlo, whi = ci(walls)
        print(f"| {cell} | {len(got)} of {len(v)} | {m/1000:.0f}k ± {sd/1000:.0f}k | [{lo/1000:.0f}k, {hi/1000:.0f}k] | {wm:.1f} ± {wsd:.1f} | [{wlo:.1f}, {whi:.1f}] | {per} |")
    else:
        print(f"| {cell} | 0 of {len(v)} | — | — | — | — | {per} |")
