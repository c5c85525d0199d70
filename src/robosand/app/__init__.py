"""The application layer: wiring runs (the twin or the drivers into the loop), commissioning, sweeps."""
