"""Plants, the closed-loop simulator and closed-loop metrics."""
