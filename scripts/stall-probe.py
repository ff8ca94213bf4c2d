#!/usr/bin/env python3
"""How often this machine stops a process that wants to run: a 1 ms sleep loop.

    scripts/stall-probe.py [SECONDS]            (default 30)
    chrt -f 50 scripts/stall-probe.py 60        on SCHED_FIFO, as run.sh runs the nodes
    scripts/uml.sh scripts/stall-probe.py 30    inside User-Mode Linux

Prints the wake-up intervals' p50, p99 and p99.9, the count of those over 4 ms and each of
them with its wall-clock time (seconds modulo 1000), so that two probes, one on the host and
one inside User-Mode Linux at the same time, show whether a stall is the host's or the
guest's. Exit status 2 on a bad argument.
"""
import sys
import time


def main(argv):
    try:
        seconds = float(argv[1]) if len(argv) > 1 else 30.0
        if not 0 < seconds <= 3600:
            raise ValueError
    except ValueError:
        print(f"stall-probe: SECONDS is a number in (0, 3600], not {argv[1]!r}", file=sys.stderr)
        return 2
    start = prev = time.monotonic()
    gaps, stalls = [], []
    while prev - start < seconds:
        time.sleep(0.001)
        now = time.monotonic()
        gaps.append(now - prev)
        if now - prev > 0.004:
            stalls.append((time.time() % 1000, (now - prev) * 1e3))
        prev = now
    gaps.sort()
    q = lambda p: gaps[min(len(gaps) - 1, int(len(gaps) * p))] * 1e3
    print(f"{len(gaps)} wake-ups in {seconds:g} s: p50 {q(0.5):.2f} ms, p99 {q(0.99):.2f} ms, "
          f"p99.9 {q(0.999):.2f} ms; {len(stalls)} over 4 ms, the longest {max((g for _, g in stalls), default=0):.1f} ms")
    for at, g in stalls:
        print(f"  at {at:8.3f}: {g:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
