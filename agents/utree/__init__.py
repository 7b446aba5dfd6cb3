"""U-Tree state abstraction (thesis ch. 4): array trees, sample stores, criteria, the learner."""
