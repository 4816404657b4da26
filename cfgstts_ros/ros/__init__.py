"""ROS 2 side of cfgstts_ros: the only subpackage that imports rclpy and message types.

Modules: ``params`` (node parameters: declaration, descriptors, validation),
``conversions`` (model results -> messages, no per-element loops), ``outputs``
(publishers plus recording/Rerun sinks), ``gearbox`` (the node and its ``main``).
"""
