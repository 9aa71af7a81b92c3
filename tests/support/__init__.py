"""What the tests share: synthetic motions, paths to the real data, and the real bridge run as a process."""
