"""Learners: flat SARSA now; U-Tree, ensembles, CLASS and Compact Q-learning later.

``agents.loop`` runs any learner on any task one episode at a time.
"""
