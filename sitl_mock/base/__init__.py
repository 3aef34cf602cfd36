"""The bottom layer every part of the mock shares: rotations, array helpers, the tick and
the simulated clock, and the compiled kernels (a leaf: it imports nothing of the mock)."""
