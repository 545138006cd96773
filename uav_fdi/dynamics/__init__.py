"""Dynamics back-ends: the built-in 6-DOF and JSBSim, behind one interface."""
