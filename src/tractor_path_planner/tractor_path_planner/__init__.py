"""Timed reference trajectories: trapezoidal straight segments and blended corners (eqs. 15-21)."""
