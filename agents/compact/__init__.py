"""Compact (integer-only) Q-learning for an 8-bit micro-controller (thesis ch. 3).

``rng`` is the 16-bit generator shared by Python, C and the AVR build; ``learner``
holds the compact learner (eqs 3.7, 3.8, 3.10) and its float baseline (sec. 3.7);
``export`` writes the learner as C99 source.
"""
