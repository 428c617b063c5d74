"""The SUMO co-simulation: buses in traffic, each with its own on-line ECP."""
