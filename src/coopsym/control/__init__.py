"""Controllers, each decentralized: arm i's law is a CasADi Function of its own signals only.

Control laws are *symbolic* definitions (they build SX from the symbolic models), compiled with the plant into
one simulation loop by :mod:`coopsym.sim.engine`.
"""
