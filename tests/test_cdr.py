"""The hand-packed CDR of the control loop's messages against rclpy's own serialization."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from parkact_msgs.msg import Current, MotorCommand, SupplyVoltage
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from parkact_ros import wire as cdr

secs = st.integers(-2**31, 2**31 - 1)
nanos = st.integers(0, 999_999_999)
floats = st.floats(allow_nan=False)
frame_ids = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=12)
names = st.text(st.characters(min_codepoint=97, max_codepoint=122), min_size=0, max_size=20)


def stamp(m):
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


@settings(max_examples=300, deadline=None)
@given(secs, nanos, floats, st.booleans(), st.booleans(), frame_ids)
def test_motor_command_both_ways(sec, nanosec, v, en, release, frame):
    m = deserialize_message(cdr.encode_motor_command(sec, nanosec, v, en, release, frame.encode()), MotorCommand)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.voltage, m.enable,
            m.release_latch) == (sec, nanosec, frame, v, en, release)
    ref = MotorCommand(voltage=v, enable=en, release_latch=release)
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = sec, nanosec, frame
    assert cdr.decode_motor_command(serialize_message(ref)) == (stamp(ref), v, en, release)


@settings(max_examples=300, deadline=None)
@given(secs, nanos, floats, st.booleans(), frame_ids)
def test_current_both_ways(sec, nanosec, i, held, frame):
    m = deserialize_message(cdr.encode_current(sec, nanosec, i, held, frame.encode()), Current)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.current, m.watchdog_tripped) == \
        (sec, nanosec, frame, i, held)
    ref = Current(current=i, watchdog_tripped=held)
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = sec, nanosec, frame
    assert cdr.decode_current(serialize_message(ref)) == (stamp(ref), i, held)
    assert cdr.header_stamp_s(serialize_message(ref)) == stamp(ref)


@settings(max_examples=300, deadline=None)
@given(secs, nanos, names, floats, frame_ids)
def test_joint_position_both_ways(sec, nanosec, name, x, frame):
    m = deserialize_message(cdr.encode_joint_position(sec, nanosec, name.encode(), x, frame.encode()), JointState)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, list(m.name), list(m.position),
            len(m.velocity), len(m.effort)) == (sec, nanosec, frame, [name], [x], 0, 0)


@settings(max_examples=300, deadline=None)
@given(secs, nanos, st.lists(names, max_size=4), st.lists(floats, max_size=4), st.lists(floats, max_size=3), frame_ids)
def test_joint_position_of_any_joint_state(sec, nanosec, joint_names, position, velocity, frame):
    ref = JointState(name=joint_names, position=position, velocity=velocity)
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = sec, nanosec, frame
    assert cdr.decode_joint_position(serialize_message(ref)) == (stamp(ref), position[0] if position else None)


def test_truncated_data_is_an_error_not_a_value():
    data = cdr.encode_motor_command(1, 2, 3.0, True)
    for n in (0, 3, 10, len(data) - 1):
        with pytest.raises(Exception):
            cdr.decode_motor_command(data[:n])


def test_nan_and_inf_survive_the_round_trip():
    for v in (math.nan, math.inf, -math.inf):
        t, got, en, _ = cdr.decode_motor_command(cdr.encode_motor_command(0, 0, v, True))
        assert (math.isnan(got) and math.isnan(v)) or got == v


@settings(max_examples=200, deadline=None)
@given(secs, nanos, floats, frame_ids)
def test_supply_voltage_both_ways(sec, nanosec, v, frame):
    m = deserialize_message(cdr.encode_supply_voltage(sec, nanosec, v, frame.encode()), SupplyVoltage)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.voltage) == (sec, nanosec, frame, v)
    ref = SupplyVoltage(voltage=v)
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = sec, nanosec, frame
    assert cdr.decode_supply_voltage(serialize_message(ref)) == (stamp(ref), v)


@settings(max_examples=100, deadline=None)
@given(secs, nanos)
def test_clock_matches_rclpy(sec, nanosec):
    from rosgraph_msgs.msg import Clock
    ref = Clock()
    ref.clock.sec, ref.clock.nanosec = sec, nanosec
    assert deserialize_message(cdr.encode_clock(sec, nanosec), Clock) == ref


@settings(max_examples=200, deadline=None)
@given(secs, nanos, st.lists(names, max_size=4), st.lists(floats, max_size=4), st.lists(floats, max_size=4),
       frame_ids)
def test_joint_states_match_rclpy(sec, nanosec, joint_names, position, velocity, frame):
    ref = JointState(name=joint_names, position=position, velocity=velocity)
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = sec, nanosec, frame
    # (rclpy's bytes carry garbage in their padding: the decoded messages are compared)
    assert deserialize_message(cdr.encode_joint_states(sec, nanosec, tuple(n.encode() for n in joint_names),
                                                       tuple(position), tuple(velocity), frame.encode()),
                               JointState) == ref


@settings(max_examples=200, deadline=None)
@given(secs, nanos, st.lists(floats, min_size=9, max_size=9), st.lists(st.booleans(), min_size=3, max_size=3),
       st.integers(0, 2**32 - 1), frame_ids)
def test_plant_state_matches_rclpy(sec, nanosec, f, b, faults, frame):
    from parkact_msgs.msg import PlantState
    ref = PlantState(cable_position=f[0], drive_runner_position=f[1], motor_speed=f[2], motor_current=f[3],
                     motor_voltage=f[4], supply_voltage=f[5], spring_force=f[6], gearbox_force=f[7],
                     latched=b[0], magnet_powered=b[1], bridge_enabled=b[2], cable_speed=f[8], faults=faults,
                     command_age=f[0] * 0.5)
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = sec, nanosec, frame
    assert deserialize_message(cdr.encode_plant_state(sec, nanosec, *f[:8], *b, f[8], faults, f[0] * 0.5,
                                                      frame.encode()), PlantState) == ref


@settings(max_examples=200, deadline=None)
@given(secs, nanos, st.lists(st.booleans(), min_size=3, max_size=3), st.lists(st.integers(0, 65535), min_size=6,
       max_size=6), st.integers(0, 2**32 - 1), st.integers(0, 255), floats, floats, floats,
       st.lists(st.integers(0, 2**32 - 1), min_size=5, max_size=5), frame_ids)
def test_rig_state_matches_rclpy(sec, nanosec, b, u16, mcu_us, bridge, duty, rtt, rtt2, u32, frame):
    from parkact_msgs.msg import RigState
    ref = RigState(link_up=b[0], sample_seq=u16[0], mcu_time_us=mcu_us, pot_counts=u16[1], current_counts=u16[2],
                   supply_counts=u16[3], bridge_state=bridge, watchdog_tripped=b[1], mcu_faults=u16[4],
                   last_command_seq=u16[5], duty=duty, round_trip=rtt, round_trip_receipt=rtt2, frames=u32[0],
                   crc_errors=u32[1],
                   lost_frames=u32[2], mcu_resets=u32[3], watchdog_trips=u32[4], latch_released=b[2])
    ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id = sec, nanosec, frame
    got = cdr.encode_rig_state(sec, nanosec, b[0], u16[0], mcu_us, u16[1], u16[2], u16[3], bridge, b[1], u16[4],
                               u16[5], duty, rtt, rtt2, *u32, b[2], frame.encode())
    assert deserialize_message(got, RigState) == ref
