"""``main`` of a parkact node: signals, bad setup, the managed nodes' autostart, the spin."""
from __future__ import annotations

import faulthandler
import signal
import sys
import threading
from contextlib import contextmanager

#: the signals that stop a node cleanly (a service manager sends SIGTERM, a closed terminal SIGHUP)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: s: a node's teardown taking longer dumps its threads' tracebacks (launchers wait 5 s). Past
#: the writers' stop flush (``node.stop_flush_s``, 2 s: a reader that never acknowledges, a killed
#: controller, holds it that long): at 2 s the dump fired as the flush ended, and walking the
#: frames of the thread then logging its warning crashed the plant (exit -11), in the middle of
#: Fast DDS's shared-memory port handling: a port segment left half made hung every later
#: participant on the machine that opened it (see ``use_parkact_middleware``)
SLOW_STOP_S = 4.0
#: dumps every thread's Python traceback on stderr, wherever the node is (a launcher sends it
#: before its SIGKILL, so a node that never reached its teardown still says where it hung)
DUMP_SIGNAL = signal.SIGUSR1


@contextmanager
def stop_signals_interrupt():
    """For the block, SIGTERM and SIGHUP raise KeyboardInterrupt as SIGINT does, so a command's
    one ``except KeyboardInterrupt`` stops what it started whichever signal came; yields the list
    of the signals that came. (A KeyboardInterrupt raised while rclpy was calling back into
    Python surfaces as pybind11's RuntimeError: a non-empty list tells that from a failure.)
    The handlers before are restored at the end."""
    signalled: list[int] = []

    def stop(signum, frame):
        signalled.append(signum)
        raise KeyboardInterrupt
    old = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield signalled
    finally:
        for s, h in old.items():
            signal.signal(s, h)


#: Fast DDS's transports for every parkact process (an explicit setting in the environment wins)
TRANSPORTS = "UDPv4"


def use_parkact_middleware() -> None:
    """Fast DDS as every parkact process runs it, however it was started; read when the
    participant is made, so call before ``rclpy.init``. A value already in the environment wins.

    - ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` (loopback on one host), not shared memory. Over shared
      memory a writer is held up by its readers' ports: a reader process starting, ending or
      stopped (the CLI tools a user runs beside the stack; a recorder descheduled) stalled the
      real-time plant's publish for up to 345 ms, and a recorder stopped for 2.5 s was, in 1 of 6
      runs, never sent to again. ``parkact soak --interactive --realtime --minutes 1 --load 0``,
      three runs each: shared memory 1 latched fault in each, 1-8 watchdog trips, 30-1927 periods
      missed; UDP 0 faults, 0 trips, 11 missed. The nodes announce UDP locators only, so every
      reader, the upstream ``ros2`` tools included, reaches them over UDP.
    - ``FASTRTPS_DEFAULT_PROFILES_FILE`` = ``config/fastdds.xml`` (heartbeats, announcements, and
      4 MiB socket buffers: with the default 208 KiB a descheduled recorder lost samples in DDS,
      and took a burst at 25-31k msgs/s; with 4 MiB, 42k, all the publisher sent, and nothing lost
      in 20 s of real time, twice: ``parkact bench record --duration 20``).
    - ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (or the deprecated ``ROS_LOCALHOST_ONLY=1``),
      as the tests run, with the two settings above: the range becomes ``SYSTEM_DEFAULT`` and the
      profile :func:`localhost_profile_file`, which keeps discovery on this host as rmw does, over
      UDP alone. With LOCALHOST rmw_fastrtps sets its own transports, shared memory and UDP with
      208 KiB buffers, whatever the two say. A process that dies while making a shared-memory
      port leaves its segment empty, and every participant that opens that port afterwards
      waits for it for good, in any domain, until the empty ``/dev/shm/fastrtps_port<N>`` is
      removed (``fastdds shm clean`` leaves it): a plant crashed at its stop hung every later
      stack of a suite run so. A transport or profile of the user's own keeps rmw's LOCALHOST."""
    import os

    from parkact_common.config import config_path
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", TRANSPORTS)
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(config_path("fastdds.xml")))
    localhost = (os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "LOCALHOST"
                 or (not os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
                     and os.environ.get("ROS_LOCALHOST_ONLY") == "1"))
    ours = (os.environ["FASTDDS_BUILTIN_TRANSPORTS"] == TRANSPORTS
            and os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(config_path("fastdds.xml")))
    if localhost and ours:
        peers = tuple(p.strip() for p in os.environ.get("ROS_STATIC_PEERS", "").split(";") if p.strip())
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(localhost_profile_file(peers))
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        os.environ[GIVEN_RANGE_VAR] = "LOCALHOST"


#: set by :func:`use_parkact_middleware` when it turned a LOCALHOST range into its own profile
GIVEN_RANGE_VAR = "PARKACT_GIVEN_DISCOVERY_RANGE"


def upstream_tool_env() -> dict[str, str]:
    """The Fast DDS settings an upstream ``ros2`` tool started beside this process would run
    with (the same range as given, shared memory and UDP): the overrides for its environment."""
    import os

    from parkact_common.config import config_path
    env = {"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"}
    if os.environ.get(GIVEN_RANGE_VAR):
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ[GIVEN_RANGE_VAR],
                   FASTRTPS_DEFAULT_PROFILES_FILE=str(config_path("fastdds.xml")))
    return env


def localhost_profile_file(static_peers: tuple[str, ...] = ()):
    """The path of ``config/fastdds.xml`` made into localhost discovery over UDP
    (:func:`parkact_ros.fastdds_profile.localhost_udp_profile`), written once per content under
    this user's temporary folder (every process of a run reads the same file). Peers given by
    name are resolved here, as rmw resolves them."""
    import hashlib
    import os
    import socket
    import tempfile
    from pathlib import Path

    from parkact_common.config import config_path

    from .fastdds_profile import localhost_udp_profile
    addresses = []
    for peer in static_peers:
        try:
            addresses.append(socket.gethostbyname(peer))
        except OSError as e:
            raise SystemExit(f"ROS_STATIC_PEERS: cannot resolve {peer!r}: {e}") from None
    text = localhost_udp_profile(config_path("fastdds.xml"), tuple(addresses))
    folder = Path(tempfile.gettempdir()) / f"parkact-fastdds-{os.getuid()}"
    folder.mkdir(mode=0o700, exist_ok=True)
    path = folder / f"localhost-{hashlib.sha256(text.encode()).hexdigest()[:16]}.xml"
    if not path.exists() or path.read_text() != text:
        # whole or not at all: another process may be reading it
        tmp = folder / f".{path.name}.{os.getpid()}"
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def init_keeping_our_handlers(args=None) -> None:
    """``rclpy.init`` without rclpy's signal handlers: its own shuts the context down (or raises
    KeyboardInterrupt) wherever the loop is, and a wait set then fails to build; the caller's
    handlers only set a flag its loop checks between rounds."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)


def _refusal_before_start(name: str, stop) -> str | None:
    """For a node that is not managed (its subscriptions act once made): the namesake check of
    :mod:`parkact_ros.namesakes` before it exists, through a bare node of its name (the same
    remappings and parameter files), unless that node's ``check_namesakes`` is false."""
    from rclpy.node import Node

    from .namesakes import refusal_beside_a_namesake
    probe = Node(name, automatically_declare_parameters_from_overrides=True)
    try:
        if probe.has_parameter("check_namesakes") and probe.get_parameter("check_namesakes").value is False:
            return None
        return refusal_beside_a_namesake(probe, stop, step="start")
    finally:
        probe.destroy_node()


def run_node(factory, label: str, args=None, executor_factory=None, setup_errors=(),
             namesake_check: str | None = None) -> int:
    """Create the node, spin it until a stop signal, tear it down; returns the exit code.

    A bad parameter (or any of ``setup_errors``) is one clear line on stderr and exit code 2.
    SIGINT, SIGTERM and SIGHUP only set a flag that the spin loop checks between rounds
    (rclpy's own handler raises KeyboardInterrupt wherever the interpreter is: once in the
    middle of a message take, that surfaced as a RuntimeError and exit code 1).

    A managed node (:class:`parkact_ros.managed_node.ManagedNode`) whose ``autostart`` is true is
    configured and activated here (a failed configure is exit code 2 with the node's reason),
    once the graph lists no other node of its name (:mod:`parkact_ros.namesakes`; exit code 2);
    on the way out an active one is deactivated (the motor off) and shut down. A node with a
    ``hot_path`` (:class:`parkact_ros.hot_path.HotPath`) is spun by it; a ``close()`` runs last.
    A node that is not managed makes the same check before it is created when ``namesake_check``
    names it (its parameter ``check_namesakes``, false from the launcher, turns it off).
    """
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn

    from parkact_common.blas import one_blas_thread
    from parkact_common.params_io import ParameterError
    from parkact_common.parent import die_with_parent

    from .hot_path import HotPath, drain
    from .managed_node import AWAITING_CONFIGURE, ManagedNode
    from .namesakes import refusal_beside_a_namesake
    die_with_parent()                                     # (parkact_common.parent)
    one_blas_thread()                                     # (parkact_common.blas says why)
    use_parkact_middleware()
    init_keeping_our_handlers(args)
    stop = threading.Event()
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda *_: stop.set())
    faulthandler.register(DUMP_SIGNAL, all_threads=True)
    # and on a fatal signal: a controller that aborted as it stopped ("pure virtual method
    # called", exit -6: twice in some 40 stack stops on a busy day) left no trace of where it was
    faulthandler.enable(all_threads=True)
    if namesake_check is not None:
        refusal = _refusal_before_start(namesake_check, stop.is_set)
        if refusal is not None or stop.is_set():
            if refusal is not None:
                print(f"{label}: {refusal}", file=sys.stderr)
            rclpy.try_shutdown()
            return 2 if refusal is not None else 0
    try:
        node = factory()
    except (ParameterError, FileNotFoundError, InvalidParameterValueException, InvalidParameterTypeException,
            *setup_errors) as exc:
        print(f"{label}: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    managed = isinstance(node, ManagedNode)
    if managed and node.autostart:
        # started by hand: the launcher's one-stack-to-a-domain check is this node's own
        refusal = refusal_beside_a_namesake(node, stop.is_set)
        if refusal is not None or stop.is_set():
            if refusal is not None:
                print(f"{label}: {refusal}", file=sys.stderr)
            node.destroy_node()
            rclpy.try_shutdown()
            return 2 if refusal is not None else 0
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            print(f"{label}: configure failed: {node.setup_error or 'see the log'}", file=sys.stderr)
            node.destroy_node()
            rclpy.try_shutdown()
            return 2
        node.trigger_activate()
    elif managed:
        node.get_logger().info(f"{AWAITING_CONFIGURE} {node.get_fully_qualified_name()}/change_state")
    executor = executor_factory() if executor_factory else SingleThreadedExecutor()
    executor.add_node(node)
    hot: HotPath | None = node.hot_path if isinstance(getattr(node, "hot_path", None), HotPath) else None
    try:
        while not stop.is_set() and rclpy.ok():
            if hot is not None:
                hot.spin(executor)
            else:
                executor.spin_once(timeout_sec=0.1)
        if hot is not None:
            drain(hot.subscriptions)                         # what is still queued
    finally:
        # a node still tearing down after this long says where each of its threads is (on
        # stderr: the log), before a launcher's SIGKILL leaves nothing to read
        faulthandler.dump_traceback_later(SLOW_STOP_S, exit=False)
        if hot is not None:
            hot.close()                                      # before its subscriptions go
        if managed:
            try:
                node.trigger_shutdown()                      # deactivate (motor off), release
            except Exception as exc:  # noqa: BLE001 - already finalized: nothing to release
                node.get_logger().debug(f"shutdown transition: {exc}")
        if hasattr(node, "close"):
            node.close()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
    _exit_after_teardown(0)
    return 0


def _exit_after_teardown(code: int) -> None:
    """End the process once the node and its context are torn down (motor off sent, entities and
    participant deleted, the ROS log closed): what the interpreter's own exit would add is freeing
    handles the context no longer owns. Fast DDS teardown aborts now and then ("pure virtual method
    called", eProsima/Fast-DDS#3368); here a controller aborted at exit in 2 of some 40 stack
    stops, exit code -6 instead of 0, with nothing left to do."""
    import os
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


class ros_session:
    """``with ros_session():`` rclpy initialised for a command's library call (and shut down
    after), unless the caller has initialised it already."""

    def __enter__(self):
        import rclpy
        self._own = not rclpy.ok()
        if self._own:
            rclpy.init()
        return self

    def __exit__(self, *exc):
        import rclpy
        if self._own:
            rclpy.try_shutdown()
