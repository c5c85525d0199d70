"""The application layer: wiring runs, commissioning a cell and studies over many runs."""
