"""
The simulated, faultable SEA joint: plant, sensors, faults and the simulation.

Imports the core only (its parameter definitions and checks); seeded, chunk-invariant.
"""
