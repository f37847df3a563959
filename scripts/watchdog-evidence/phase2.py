"""Worst phase: the largest outage that stays up, for stall starts across the transient (in-process sweeps, 1 ms bisection in [1, 1000] ticks)."""
import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from outage import CONFIGS, phase_sweep


def ats(case, c):
    a = list(range(100, 5001, 100)) + list(range(6000, 100000, 6000))
    return sorted(set(a + list(range(25, 3001, 25)))) if c.endswith("lesomeas") else a


phase_sweep("phase2.json", CONFIGS, ats)
