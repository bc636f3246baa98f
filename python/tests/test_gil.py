"""The GIL is released while a plan runs: another Python thread keeps running meanwhile."""

import sys
import threading

import hfta


def test_python_threads_run_while_hfta_plans(hemisphere):
    count = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    interval = sys.getswitchinterval()
    # A short switch interval bounds what the spinner could run at the call's edges, were the
    # GIL held through it: 0.5 ms, a few thousand increments.
    sys.setswitchinterval(0.0005)
    t = threading.Thread(target=spin)
    t.start()
    try:
        before = count[0]
        p = hfta.plan(hemisphere, (12, 6), (32, 6), candidates=512, backend="cpu")
        during = count[0] - before
    finally:
        stop.set()
        t.join()
        sys.setswitchinterval(interval)
    # Released, the spinner runs through the whole plan: 390,000 increments in a 0.13 s plan
    # (release build, 2 cores shared with the rollouts). Held, it runs only where the holder
    # checks for a switch: 27,000 times in 0.8 s of `sum(range(3e7))`, measured the same way.
    total = p.times["total_s"]
    assert during > 150_000, f"the other thread ran {during} times during a {total:.3f} s plan"
