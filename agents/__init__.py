"""Learners, pure (no files, processes or network): flat SARSA, U-Tree, ensembles, CLASS,
weighted strategy sharing, Compact Q-learning and the InsBot controller.

``sarsa`` (thesis 4.6), ``utree/`` (the tree as arrays, its samples, the seven
splitting criteria, the learner), ``ensemble`` (5.3.1), ``classtree/`` (CLASS:
merge, balance, prune), ``sharing`` and ``combine`` (a round of cooperation over
several learners), ``compact/`` (the integer-only learner of chapter 3, with its C
and PIC16 ports), ``insbot/`` (the behaviour-based controller of chapter 2);
``learners`` builds and restores them by name, ``codec`` and ``checkpoint`` encode
their whole state, and ``loop`` runs any learner on any task one episode at a time.
"""
