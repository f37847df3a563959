"""Worst phase, denser: stall starts every 250 ms over 0.25-5 s (every 50 ms over 0.05-3 s for case 3 HRNTSMC),
skipping starts already in phase.json/phase2.json; 1 ms bisection of T in [1, 1000] ticks, in process."""
import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from outage import CONFIGS, phase_sweep

order = [c for c in CONFIGS if c[1].endswith("lesomeas")] + [c for c in CONFIGS if not c[1].endswith("lesomeas")]
phase_sweep("phase3.json", order,
            lambda case, c: list(range(50, 3001, 50)) if c.endswith("lesomeas") else list(range(250, 5001, 250)),
            skip=("phase.json", "phase2.json"))
