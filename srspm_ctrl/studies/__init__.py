"""Studies over many runs or formulations: the formulation comparison, parameter sweeps."""
