"""The application layer: wiring runs, commissioning a cell and sweeps from the layers below."""
