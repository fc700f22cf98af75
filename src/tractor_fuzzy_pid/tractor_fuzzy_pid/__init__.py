"""Self-tuning fuzzy PID position control of the tractor (paper Figs. 5-8, Table 1, eqs. 22-23)."""
