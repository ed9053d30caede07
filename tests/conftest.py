"""Every test run gets its own ROS_DOMAIN_ID (one no other run on this machine holds) and
localhost-only discovery (set before rclpy starts, inherited by the node processes), so
parallel runs never cross-talk; and one BLAS thread, as every parkact process has
(``parkact_common.blas``: the suite's own identifications beside a real-time stack would
otherwise wait on a worker left on the stack's core)."""
import os
import random


def _claim_a_domain(first: int = 1, last: int = 100) -> tuple[int, object]:
    """A domain id no other run on this machine holds: each run keeps an flock on a file per
    id for its lifetime (picked at random alone, two suites on one machine shared a domain 1
    time in 100, and each judged the other's nodes). The held file is returned to keep open."""
    import fcntl
    import tempfile
    ids = list(range(first, last + 1))
    random.Random(os.getpid() ^ int.from_bytes(os.urandom(4), "little")).shuffle(ids)
    for d in ids:
        f = open(os.path.join(tempfile.gettempdir(), f"parkact-test-domain-{d}.lock"), "a")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return d, f
        except OSError:
            f.close()
    raise RuntimeError(f"every test domain {first}..{last} is held by another run on this machine")


if "PARKACT_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["PARKACT_TEST_DOMAIN_ID"]
else:
    _domain_id, _domain_lock = _claim_a_domain()
    os.environ["ROS_DOMAIN_ID"] = str(_domain_id)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("RCUTILS_LOGGING_USE_STDOUT", "1")

from parkact_common.blas import one_blas_thread  # noqa: E402  (after the environment above)
from parkact_ros.node_main import use_parkact_middleware  # noqa: E402

one_blas_thread()
# the tests' own participants speak as the nodes do: localhost discovery over UDP alone
use_parkact_middleware()


import signal  # noqa: E402
import time  # noqa: E402

import pytest  # noqa: E402

#: what this run's processes carry (they inherit the environment): another run on this machine,
#: even on the same domain, is not ours to judge or to kill
os.environ["PARKACT_TEST_RUN"] = f"{os.getpid()}-{os.urandom(4).hex()}"
_RUN_ENTRY = f"PARKACT_TEST_RUN={os.environ['PARKACT_TEST_RUN']}".encode()


def _our_processes() -> dict[int, str]:
    """Every process started by this run (the node processes the tests start inherit its
    ``PARKACT_TEST_RUN``), but this one: pid -> command line."""
    found = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                if _RUN_ENTRY not in f.read().split(b"\0"):
                    continue
            with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
            with open(f"/proc/{entry.name}/stat", "rb") as f:
                if f.read().rsplit(b")", 1)[1].split()[0] == b"Z":
                    continue                      # exited, its parent not yet told
        except OSError:
            continue                              # gone meanwhile, or not ours to read
        found[int(entry.name)] = cmd
    return found


@pytest.fixture(scope="module", autouse=True)
def no_process_outlives_its_module(request):
    """A module's tests leave no process of theirs behind: a leaked node answers the next module's
    service calls and publishes into its topics (its recorder, its controller status). One still
    there 10 s after the module ends is killed and named, failing the module's last test (one
    already there when the module began is named as an earlier module's)."""
    earlier = set(_our_processes())
    yield
    deadline = time.monotonic() + 10.0
    while (left := _our_processes()) and time.monotonic() < deadline:
        time.sleep(0.2)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    assert not left, f"{len(left)} process(es) left running (killed now): " + "; ".join(
        f"{p} ({'from an earlier module' if p in earlier else request.module.__name__}): {c[:200]}"
        for p, c in left.items())


def pytest_runtest_logreport(report):
    """With ``PARKACT_FAILURE_LOG`` set, each failure's report is appended to that file as it
    happens: a long run beside a loaded machine, stopped before its end, prints no summary, and
    its failures were known only by their positions in the progress line."""
    path = os.environ.get("PARKACT_FAILURE_LOG")
    if path and report.failed:
        with open(path, "a") as f:
            f.write(f"==== {report.nodeid} ({report.when}, {time.strftime('%H:%M:%S')})\n"
                    f"{report.longreprtext}\n{report.capstdout[-4000:]}\n{report.capstderr[-4000:]}\n")
