#!/usr/bin/env python3
"""Measure the in-process car's speed and memory and print the table of
docs/performance.md (and the README's performance section).

    scripts/perf.sh            # builds in release, then runs this
    scripts/perf.py --runs 3   # fewer repeats on a slow machine

Each figure is the median of --runs runs (5 by default), one process per run:
  sim loop    simulated seconds / wall seconds of the run itself (the plant's
              `in-process run done wall_s` line), the paper's five scenarios;
  whole run   simulated seconds / wall seconds of `plant run` from start to exit
              (parse, run, bus.log, timeseries.csv, figures);
  300 s/10 s  a roll-out at 100 km/h with no braking, 10 s and 300 s long;
  memory      the most resident memory of `plant run` on the 300 s roll-out (GNU
              time's %M where /usr/bin/time is: a child's ru_maxrss as this
              script's own wait4 reads it starts at the forking Python's ~15 MB);
  plant alone every valve switching at 90 Hz (`examples/profile --pwm`);
  sweep       sweeps/speed-mu.toml (60 runs), --jobs 2 against --jobs 1;
  reference   a fixed f64 workload (`examples/profile --reference`, best of 3 per
              run): each rate times its time is the machine-independent figure
              (simulated seconds per reference loop), the same on a machine twice as
              fast, so two machines' tables can be compared.
"""
import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
PLANT = TARGET / "release" / "plant"
PROFILE = TARGET / "release" / "examples" / "profile"
SCENARIOS = ["variable-strength", "constant-strength", "conventional", "abs", "integrated"]


GNU_TIME = "/usr/bin/time"


def run(cmd, env=None):
    """Run cmd; return (wall s, max RSS KiB, stdout+stderr)."""
    measured = os.access(GNU_TIME, os.X_OK)
    with tempfile.NamedTemporaryFile("r", suffix=".rss") as rss_file:
        full = [GNU_TIME, "-f", "%M", "-o", rss_file.name, *cmd] if measured else cmd
        t0 = time.perf_counter()
        p = subprocess.Popen(full, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
        out = p.stdout.read().decode(errors="replace")
        _, status, usage = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        if os.waitstatus_to_exitcode(status) != 0:
            sys.exit(f"error: {' '.join(map(str, cmd))} failed:\n{out}")
        rss = int(rss_file.read().split()[-1]) if measured else usage.ru_maxrss
    return wall, rss, out


def simulated_s(out_dir):
    with open(Path(out_dir) / "timeseries.csv", "rb") as f:
        f.seek(-4096, os.SEEK_END) if f.seek(0, os.SEEK_END) > 4096 else f.seek(0)
        last = f.read().decode().strip().splitlines()[-1]
    return float(last.split(",")[0])


def plant_run(scenario, tmp, extra=()):
    out = Path(tmp) / "out"
    env = dict(os.environ, RUST_LOG="info")
    wall, rss, log = run([PLANT, "-v", "run", scenario, "--out", out, *extra], env)
    m = re.search(r'in-process run done.*?wall_s="?([0-9.]+)', log)
    if not m:
        sys.exit(f"error: no 'in-process run done' line from {scenario}:\n{log}")
    return simulated_s(out), float(m.group(1)), wall, rss


def rollout(tmp, seconds):
    p = Path(tmp) / f"rollout-{seconds}.toml"
    p.write_text(
        f'name = "rollout-{seconds}"\ndescription = "roll-out at 100 km/h, no braking"\n'
        "[initial]\nspeed_kmh = 100.0\nsoc = 0.7\ncvt_ratio = 1.55\n[road]\nmu = 0.8\n"
        f"[driver]\nstrength = [[0.0, 0.0], [{seconds}.0, 0.0]]\n[run]\nmax_time_s = {seconds}.0\n"
    )
    return p


def median(xs):
    return statistics.median(xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5, help="runs per figure (median), default 5")
    args = ap.parse_args()
    for exe in (PLANT, PROFILE):
        if not exe.exists():
            sys.exit(f"error: {exe} is missing: run scripts/perf.sh (it builds in release first)")
    n = max(1, args.runs)
    refs = []
    for _ in range(n):
        _, _, out = run([PROFILE, "--reference"], dict(os.environ, REPEAT="3"))
        refs.append(float(re.search(r"best of \d+: ([0-9.]+) ms", out).group(1)) * 1e-3)
    ref = median(refs)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        loop, whole = [], []
        for s in SCENARIOS:
            r = [plant_run(ROOT / "scenarios" / f"{s}.toml", tmp) for _ in range(n)]
            loop.append(median([sim / w for sim, w, _, _ in r]))
            whole.append(median([sim / w for sim, _, w, _ in r]))
        rows.append(("sim loop, §5 scenarios", f"{min(loop):.0f}–{max(loop):.0f} × real time", "≥ 1,000 ×"))
        rows.append(("whole `plant run`, §5 scenarios", f"{min(whole):.0f}–{max(whole):.0f} ×", "≥ 300 ×"))
        rows.append(("the same per reference loop (machine-independent)",
                     f"sim loop {min(loop) * ref:.0f}–{max(loop) * ref:.0f} s, whole run {min(whole) * ref:.0f}–{max(whole) * ref:.0f} s",
                     f"≥ {1000 * ref:.0f} s, ≥ {300 * ref:.0f} s"))
        short = [plant_run(rollout(tmp, 10), tmp) for _ in range(n)]
        long = [plant_run(rollout(tmp, 300), tmp) for _ in range(n)]
        x10 = median([sim / w for sim, _, w, _ in short])
        x300 = median([sim / w for sim, _, w, _ in long])
        rows.append(("a 300 s roll-out vs a 10 s one (whole run)", f"{x300:.0f} × vs {x10:.0f} ×", "within 10 %"))
        rss = median([r for *_, r in long]) / 1024
        nofig = median([plant_run(rollout(tmp, 300), tmp, ["--no-figures"])[3] for _ in range(n)]) / 1024
        rows.append(("max memory, 300 s roll-out", f"{rss:.0f} MB ({nofig:.0f} MB with --no-figures)", "≤ 30 MB"))
        best = []
        for _ in range(n):
            _, _, out = run([PROFILE, "--pwm"], dict(os.environ, REPEAT="3"))
            best.append(float(re.search(r"best of \d+: ([0-9.]+)x", out).group(1)))
        rows.append(("plant alone, every valve switching at 90 Hz", f"{median(best):.0f} × ({median(best) * ref:.0f} s per reference loop)", "≥ 1,000 ×"))
        sweep = ROOT / "sweeps" / "speed-mu.toml"
        one = median([run([PLANT, "sweep", sweep, "--jobs", "1", "--out", Path(tmp) / "s1"])[0] for _ in range(max(1, n // 2))])
        two = median([run([PLANT, "sweep", sweep, "--jobs", "2", "--out", Path(tmp) / "s2"])[0] for _ in range(max(1, n // 2))])
        rows.append(("sweep of 60 points, 2 threads vs 1", f"{one / two:.2f} × ({one:.1f} s → {two:.1f} s)", "≥ 1.8 ×"))
    rows.append(("reference loop (`examples/profile --reference`)", f"{ref * 1e3:.0f} ms", "-"))
    print(f"| ({os.cpu_count()} cores, median of {n}) | now | goal |")
    print("|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")


if __name__ == "__main__":
    main()
