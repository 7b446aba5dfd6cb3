"""Grid football: pure rules, the seeded game, rendering and the exact solver."""
