"""cfgstts_ros: a live virtual concentric face gear split-torque transmission for ROS 2.

Subpackages: ``model`` (pure numerics), ``recording`` (MCAP), ``viz`` (Rerun),
``ros`` (the rclpy node; the only place importing rclpy). Importing this package
imports none of them.
"""
__version__ = "0.1.0"
