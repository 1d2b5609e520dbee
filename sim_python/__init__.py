"""Reduced-order NREL 5 MW / OC4-DeepCwind simulator, baselines and scenarios."""
