"""Figures. Matplotlib is imported here only, never by the simulation core."""
