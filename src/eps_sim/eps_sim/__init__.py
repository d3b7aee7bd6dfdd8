"""eps_sim: a ROS 2 Jazzy simulator of a car with column electric power steering."""
__version__ = "0.1.0"
