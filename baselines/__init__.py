"""Baseline competitors: the greedy scheduler GRD (and, later, learned baselines)."""
