"""QoS of each parkact topic, and header stamps in seconds.

- control loop (motor_command, position, current): RELIABLE, VOLATILE; readers KEEP_LAST 1 (only
  the newest sample matters), writers KEEP_LAST 100: a lockstep plant runs at most
  ``node.recorder_lead_s`` (50 periods) ahead of a recorder, so the recorder loses nothing;
- controller status: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 10: a late joiner (the selector, the
  CLI) gets the current state at once. Depth 1 was tried: a reader a moment behind then lost the
  status that entered READY to the next periodic one, and the Shift result's duration (status
  stamps) read 0.254 s for a 0.142 s shift under load; each transition must arrive;
- the selector's decision: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 10, like the status: every
  decision must reach a recorder and a scenario runner. With depth 1 a burst of requests (a runner
  starved, then sending three at once) lost 2 of 6 decisions to the writer's overwrite, in the
  recording too; a late joiner now gets the last 10, each numbered by its counters;
- gear requests and commands: RELIABLE, VOLATILE, KEEP_LAST 10;
- ground truth (joint_states, plant/state): RELIABLE, KEEP_LAST 1000 (a recorder that falls
  behind for a moment loses nothing);
- /clock: RELIABLE, KEEP_LAST 100 (matches rclpy's best-effort time source and reliable recorders);
- /diagnostics: the ROS default (RELIABLE, KEEP_LAST 10).
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CONTROL_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                         durability=DurabilityPolicy.VOLATILE)
CONTROL_PUB_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                             durability=DurabilityPolicy.VOLATILE)
STATUS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: a reader that follows every state change (the selector's Shift goals), and the controller's
#: writer: the status's QoS, 5 s deep at its 20 Hz, so a reader starved that long still takes
#: the change (at depth 10 a selector beside a real-time stack once saw a whole shift to P go by
#: unseen: its goal's duration NaN). The writer's depth is what repairs a sample the transport
#: dropped for a stopped reader (likely its shared-memory port, filled by the 1 kHz /clock):
#: reader depth 100 alone still lost the shift in 1 of 3 runs of the SIGSTOP test. A late
#: joiner at depth 10 keeps the newest 10 of the history, as before
STATUS_FOLLOW_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
DECISION_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
REQUEST_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                         durability=DurabilityPolicy.VOLATILE)
TRUTH_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000)
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100)
#: the recorder's progress (lockstep flow control): only the newest matters
PROGRESS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1)
DIAGNOSTICS_QOS = 10

#: ``node.loop_reliability``: what the loop's topics use (a reliable writer re-sends what a cut
#: link held back once it is up again; the plant ignores a command older than its watchdog)
LOOP_RELIABILITY = ("reliable", "best_effort")


def loop_qos(reliability: str, writer: bool) -> QoSProfile:
    """The control loop's QoS (motor_command, position, current): ``reliable`` (the default:
    CONTROL_PUB_QOS for writers, CONTROL_QOS for readers) or ``best_effort``, KEEP_LAST 1 both
    ways (nothing is re-sent: a sample lost is gone, the next one a period later replaces it)."""
    if reliability == "reliable":
        return CONTROL_PUB_QOS if writer else CONTROL_QOS
    return QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1,
                      durability=DurabilityPolicy.VOLATILE)


def stamp_to_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def s_to_sec_nanosec(t_s: float) -> tuple[int, int]:
    """``t_s`` as a stamp's (sec, nanosec), to the nearest ns."""
    return divmod(int(round(t_s * 1e9)), 1_000_000_000)


def s_to_stamp(t_s: float, msg_stamp):
    msg_stamp.sec, msg_stamp.nanosec = s_to_sec_nanosec(t_s)
    return msg_stamp


def matching_qos(offered, depth: int = 1000) -> QoSProfile:
    """A reader for what the publishers ``offered`` (as rosbag2 asks): reliable and transient
    local only where every one of them is, KEEP_LAST ``depth``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=(ReliabilityPolicy.RELIABLE if all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                                            for q in offered) else DurabilityPolicy.VOLATILE))
