"""CDR encoding of the node's high-rate messages straight from numpy arrays.

rclpy's ``serialize_message`` converts nested messages (a MultiArrayLayout, a Header)
through Python and costs ~0.15-0.5 ms for one 400 x 11 table, while the node needs the
serialized bytes anyway, for the recording. So the per-chunk messages are encoded here
once, published with ``Publisher.publish`` of ``bytes`` (rclpy's raw publish) and written
to the MCAP unchanged. The encoding is ROS 2's: XCDR1 little endian (encapsulation
``00 01 00 00``), primitives aligned to their size relative to the end of the
encapsulation header, padding zeroed. Tests check that rclpy's deserializer reads every
encoding back as the message conversions.py builds. (rclpy's own serializer leaves
padding bytes uninitialized and may append a few spare bytes: only the fields compare.)
"""
from __future__ import annotations

# The encoders live in the pure recording package (ros/ may import recording/, not
# the reverse); this module keeps the node's names.
from cfgstts_ros.recording.cdr import (CdrWriter, JointStateEncoder, clock,  # noqa: F401
                                       float64_multiarray, joint_state, table)
