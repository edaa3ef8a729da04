"""Evaluation, outside the product services: metrics against ground truth, the oracle bound, the planners'
closed-loop simulator, synthetic measurement and image generators, and statistics (docs/architecture.md)."""
