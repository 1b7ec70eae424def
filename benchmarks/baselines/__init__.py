"""Algorithms the benchmarks compare CM-PIO with, on the same problem and encoding: particle swarm
(`pso`), differential evolution (`de`) and the shortest feasible path (`shortest`, Theta* on the
planner's terrain floor). Not used by `cmpio plan`."""
