"""Front-wheel-steer, rear-wheel-drive tractor: kinematic and dynamic models (paper eqs. 1-14)."""
