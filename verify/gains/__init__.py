"""Gains K and Lyapunov matrices P: designs (the closed-form max-log-det LMI gain, LQR,
Proposition 3's MPC tuning), exact validation of the decay condition, and the model's presets
(:mod:`.core`). From :mod:`verify.model`."""
