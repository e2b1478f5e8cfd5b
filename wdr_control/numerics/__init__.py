"""Numerical helpers below the model: the RK4 step, the in-memory memo and the on-disk
compile cache of CasADi functions."""
