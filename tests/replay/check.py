#!/usr/bin/env python3
"""Opens generated replay pages in a real headless Chromium and checks what they show.

For a landing2d and a waypoints3d (tailsitter) replay written by `flightschool eval --random
--replay`, it loads each page offline (file://) and reads the state the page writes into data-
attributes on <body> from Chromium's --dump-dom:

* no JavaScript errors (the page records window.onerror and unhandled rejections);
* the view and the reward-term plot are not blank (pixels read back from the canvases);
* a scripted seek to the last frame (`#seek=end`, also for a later episode) shows that episode's
  outcome;
* without a seek the page plays (time moves on).

Usage: python3 tests/replay/check.py --bin target/release/flightschool [--screenshots DIR]
"""
import argparse
import html
import os
import re
import shutil
import subprocess
import sys
import tempfile

CASES = [
    ("landing2d", ["--episodes", "4"], 2),
    ("waypoints3d-tailsitter", ["--config", "configs/waypoints3d-tailsitter-ppo.toml", "--episodes", "3"], 3),
]


def chromium_cmd():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return name
    sys.exit("check.py: no Chromium found (apt-get install -y --no-install-recommends chromium)")


def run_browser(browser, profile, url, extra, budget_ms=8000):
    cmd = [
        browser, "--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
        "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--hide-scrollbars",
        f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}",
        "--window-size=1200,660",
    ] + extra + [url]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    return out


def body_state(dom):
    m = re.search(r"<body([^>]*)>", dom)
    if not m:
        return {}
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(1)))
    return {k: html.unescape(v) for k, v in attrs.items()}


def check_page(browser, profile, path, min_ink):
    failures = []
    url = "file://" + os.path.abspath(path)
    for frag, ep in (("#seek=end", 0), ("#episode=2&seek=end", 1)):
        out = run_browser(browser, profile, url + frag, ["--dump-dom"])
        s = body_state(out.stdout)
        label = f"{os.path.basename(path)}{frag}"
        if s.get("state") != "ready":
            failures.append(f"{label}: page not ready (state {s.get('state')!r}); errors: {s.get('first-error')!r}; stderr tail: {out.stderr[-400:]!r}")
            continue
        if s.get("errors") != "0":
            failures.append(f"{label}: {s.get('errors')} JavaScript errors, first: {s.get('first-error')!r}")
        if int(s.get("episode", "-1")) != ep:
            failures.append(f"{label}: shows episode {s.get('episode')}, expected {ep}")
        frames = int(s.get("frames", "0"))
        if frames < 2 or int(s.get("frame", "-1")) != frames - 1:
            failures.append(f"{label}: at frame {s.get('frame')} of {frames}, expected the last")
        if not s.get("expected-outcome") or s.get("outcome-shown") != s.get("expected-outcome"):
            failures.append(f"{label}: shows outcome {s.get('outcome-shown')!r}, the episode ended {s.get('expected-outcome')!r}")
        if int(s.get("ink", "0")) < min_ink:
            failures.append(f"{label}: the view looks blank ({s.get('ink')} drawn pixels, expected at least {min_ink})")
        if int(s.get("plot-ink", "0")) < 500:
            failures.append(f"{label}: the reward-term plot looks blank ({s.get('plot-ink')} drawn pixels)")
        print(f"  {label}: world {s.get('world')}, {s.get('episodes')} episodes, frame {s.get('frame')}/{frames}, "
              f"outcome {s.get('outcome-shown')}, {s.get('ink')} view pixels, {s.get('plot-ink')} plot pixels, errors {s.get('errors')}")
    # Without a seek the page plays: time has moved on after the virtual-time budget.
    out = run_browser(browser, profile, url, ["--dump-dom"], budget_ms=3000)
    s = body_state(out.stdout)
    if s.get("errors") != "0" or float(s.get("time", "0")) <= 0.0:
        failures.append(f"{os.path.basename(path)}: did not play (time {s.get('time')!r}, errors {s.get('errors')!r} {s.get('first-error')!r})")
    else:
        print(f"  {os.path.basename(path)} (no seek): playing, t = {s.get('time')} s")
    return failures


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--screenshots", help="also save a screenshot of each replay here")
    args = ap.parse_args()
    browser = chromium_cmd()
    work = tempfile.mkdtemp(prefix="replay-check-")
    profile = os.path.join(work, "profile")
    failures = []
    for name, flags, min_ink in CASES:
        page = os.path.join(work, f"{name}.html")
        cmd = [args.bin, "eval", "--random", "--seed", "7"] + flags + ["--replay", page]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            failures.append(f"{name}: `{' '.join(cmd)}` failed: {r.stderr.strip()}")
            continue
        print(f"{name}: {r.stdout.strip().splitlines()[0]}")
        text = open(page, encoding="utf-8").read()
        if re.search(r"<script[^>]+src=|<link[^>]+href=|https?://(?!threejs\.org)", text):
            failures.append(f"{name}: the page refers to something outside itself")
        failures += check_page(browser, profile, page, min_ink * 10000)
        if args.screenshots:
            os.makedirs(args.screenshots, exist_ok=True)
            shot = os.path.join(args.screenshots, f"{name}.png")
            run_browser(browser, profile, "file://" + os.path.abspath(page) + "#seek=end",
                        [f"--screenshot={os.path.abspath(shot)}"])
            print(f"  screenshot: {shot}")
    shutil.rmtree(work, ignore_errors=True)
    if failures:
        print("replay check FAILED:\n  " + "\n  ".join(failures))
        sys.exit(1)
    print("replay check passed")


if __name__ == "__main__":
    main()
