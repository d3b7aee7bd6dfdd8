"""The rclpy nodes: thin adapters between topics and the parts (eps_sim.parts)."""
