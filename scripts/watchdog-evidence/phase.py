"""Worst phase: the largest outage that stays up, for stall starts across the transient (in-process sweeps, 1 ms bisection in [1, 1000] ticks)."""
import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from outage import CONFIGS, phase_sweep


def ats(case, c):
    a = list(range(500, 5001, 500)) + [20000, 50000]
    return sorted(set(a + list(range(250, 5001, 250)))) if case == 3 else a


phase_sweep("phase.json", CONFIGS, ats)
