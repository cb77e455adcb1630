"""Drawings of machines: the linkage at a configuration, animations of runs, working ranges."""

from redyn.draw.machine import draw_machine, draw_mechanism, pin_positions

__all__ = ["draw_machine", "draw_mechanism", "pin_positions"]
