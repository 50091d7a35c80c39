"""
Independent reference implementations that check the core integrator.

They share no code with ``stickslip_ros`` (only its ``Parameters`` may be passed in):
``scipy_reference`` integrates the hybrid system with a general ODE solver and event location,
``high_precision`` recomputes a given phase sequence exactly in 40-digit arithmetic.
"""
