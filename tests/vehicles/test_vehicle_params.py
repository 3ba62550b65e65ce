"""Parameter reads and writes: PX4's byte-wise integer encoding, echo completes a write."""

from __future__ import annotations

from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.vehicles.params import ParamReader, decode_param_value, encode_param_value

INT32, REAL32 = 6, 9


def _value_msg(sys_id: int, name: str, wire: float, ptype: int):  # type: ignore[no-untyped-def]
    msg = mavlink2.MAVLink_param_value_message(name.encode(), wire, ptype, 100, 3)
    msg._header = mavlink2.MAVLink_header(22, 0, 0, 0, 0, sys_id, 1)
    return msg


def test_int_values_are_bytewise_and_round_trip() -> None:
    for v in (0, 1, 5, 7, -3, 1 << 20):
        assert decode_param_value(encode_param_value(v, INT32), INT32) == v
    assert encode_param_value(2.5, REAL32) == 2.5


def test_write_is_param_set_and_completes_on_the_echo() -> None:
    r = ParamReader(timeout_s=1.0, retries=2)
    req, msgs = r.write(3, 1, "COM_OBL_RC_ACT", 5, INT32, now_s=0.0)
    (m,) = msgs
    assert m.get_type() == "PARAM_SET" and m.target_system == 3
    assert decode_param_value(m.param_value, m.param_type) == 5
    assert not req.done
    assert [x.get_type() for x in r.poll(1.1)] == ["PARAM_SET"]  # retried after the timeout
    r.handle_value(_value_msg(3, "COM_OBL_RC_ACT", encode_param_value(5, INT32), INT32))
    assert req.done and req.value == 5 and not req.timed_out


def test_write_without_echo_times_out() -> None:
    r = ParamReader(timeout_s=1.0, retries=1)
    req, _ = r.write(1, 1, "COM_OBL_RC_ACT", 5, INT32, now_s=0.0)
    r.poll(1.0)
    r.poll(2.0)
    assert req.timed_out and req.value is None


def test_c_cast_encoding_sends_and_reads_integers_as_plain_floats() -> None:
    # ArduPilot's encoding (MAVSDK uses byte-wise for every autopilot but ArduPilot)
    r = ParamReader(timeout_s=1.0, retries=2)
    req, (m,) = r.write(2, 1, "FS_GCS_ENABLE", 5, INT32, now_s=0.0, bytewise=False)
    assert m.param_value == 5.0 and m.param_value != encode_param_value(5, INT32)
    r.handle_value(_value_msg(2, "FS_GCS_ENABLE", 5.0, INT32))
    assert req.value == 5
    read, _ = r.read(2, 1, "WP_YAW_BEHAVIOR", now_s=0.0, bytewise=False)
    r.handle_value(_value_msg(2, "WP_YAW_BEHAVIOR", 3.0, INT32))
    assert read.value == 3
