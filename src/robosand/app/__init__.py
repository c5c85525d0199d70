"""The application layer: assembles runs from the knowledge, the world, the loop and the drivers."""
