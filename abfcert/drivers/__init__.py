"""Drivers answer the sampled mode's queries with transitions (the checker never simulates)."""
