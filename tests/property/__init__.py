"""The input property test's tools: a batch driver of the generated step (batch.c), its Python side (native_batch.py)."""
