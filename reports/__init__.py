"""Self-contained HTML design reports rendered from the artifacts of a design run."""
