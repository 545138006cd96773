"""Trim, linearisation and the analyses of the linear model (modes, isolability)."""
