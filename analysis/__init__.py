"""Analyses of the model beyond simulation: trajectory optimization, recoverable sets."""
