"""The operator loop (thesis Fig. 2.1), its devices, safety supervisor and run logs."""
