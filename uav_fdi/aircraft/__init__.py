"""Aircraft data: parameter files, per-surface derivatives, JSBSim XML generation."""
