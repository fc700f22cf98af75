"""The run floor: one simulated run of the closed loop on the runner's clock (the three nodes'
logic over a message bus), its faults and operator actions, and the session that prepares it and
writes the bag, metrics and plots. Imports ``analyse``, ``record`` and ``config``."""
