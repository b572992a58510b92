"""Offline algorithms, one module per family."""
