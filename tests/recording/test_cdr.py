"""The tiny CDR decoders agree with rclpy's serializer and mcap_ros2's decoder."""

import numpy as np
import pytest
from recording_helpers import float64_multi_array, setup_test_process_env

setup_test_process_env()

from mcap.records import Schema  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from cfgstts_ros.recording import CdrError, build_ros2msg_schema  # noqa: E402
from cfgstts_ros.recording.cdr import decode_float64, decode_float64_multi_array  # noqa: E402


def _mcap_ros2(type_name, data):
    schema = Schema(id=1, name=type_name, encoding="ros2msg",
                    data=build_ros2msg_schema(type_name))
    return DecoderFactory().decoder_for("cdr", schema)(data)


@pytest.mark.parametrize("shape,labels", [((400, 11), ("sample", "t_s,a,b,c")),
                                          ((1, 1), ("", "x")), ((3, 5), ("ab", "c"))])
def test_multi_array_matches_independent_decoder(shape, labels):
    values = np.random.default_rng(1).normal(size=shape)
    _, data = float64_multi_array(values, labels)
    ours = decode_float64_multi_array(data)
    ref = _mcap_ros2("std_msgs/msg/Float64MultiArray", data)
    assert ours.dims == tuple((d.label, d.size, d.stride) for d in ref.layout.dim)
    assert ours.data_offset == ref.layout.data_offset
    np.testing.assert_array_equal(ours.data, np.asarray(ref.data))
    np.testing.assert_array_equal(ours.table(), values)


def test_flat_command_without_layout():
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64, Float64MultiArray
    data = serialize_message(Float64MultiArray(data=[2136.0, -1.5]))
    ours = decode_float64_multi_array(data)
    assert ours.dims == () and list(ours.data) == [2136.0, -1.5]
    assert decode_float64(serialize_message(Float64(data=7600.25))) == 7600.25


def test_bad_payloads():
    with pytest.raises(CdrError, match="shorter than the CDR header"):
        decode_float64_multi_array(b"\x00")
    with pytest.raises(CdrError, match="encapsulation"):
        decode_float64(b"\x07\x07\x00\x00" + bytes(8))
    _, data = float64_multi_array(np.ones((4, 4)))
    with pytest.raises(CdrError, match="announced|cut short"):
        decode_float64_multi_array(data[:-9])
