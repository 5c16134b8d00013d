"""Simulation: scripted drives now; the exploration episode loop builds on these pieces."""
