"""The bench: every estimator on the identical stream, scored against the truth; one run, the Monte-Carlo suite,
the figure."""
