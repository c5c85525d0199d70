"""The operator loop (thesis Fig. 2.1) as stages on the ports, its safety supervisor, faults, pacing and run logs."""
