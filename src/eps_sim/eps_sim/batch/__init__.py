"""The batch engine: the four parts of a scenario stepped in one process, no ROS (engine.py), and the
same step code over arrays of variants for sweeps (variants.py)."""
