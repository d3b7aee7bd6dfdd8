"""The recorder: simulator topics into rosbag2 MCAP bags, lossless in lockstep (node.py)."""
