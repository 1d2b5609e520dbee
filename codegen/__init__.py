"""Exact derivation of Hong's homogeneous HOSMC with an RBFNN, and C code generation."""

__version__ = "0.1.0"
