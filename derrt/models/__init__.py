"""Sequence models that score DeRRT*'s candidate steps (DESIGN §4).

This release ships the HMM numerics (:mod:`derrt.models.hmm_math`); the model
classes and model-guided steering build on them.
"""
