"""Every ``etsearch bench ...``: speed and accuracy figures measured against an in-run baseline.

Owns the benchmark commands' measurements (energy rows, search decisions, simulated moves, noise
estimators, the recording overhead) and the drivers that run and time the protocols of
:mod:`etsearch.experiments` (the policy benchmark, the plant validation), each reporting CPU time
beside wall time. May import every subpackage but the CLI.
"""
