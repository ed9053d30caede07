"""Which readers have heard nothing for a while: the ones a node replaces.

A DDS reader can stay silent while its writers live: it never matched them, or it sits in a
re-send state it does not leave (eProsima/Fast-DDS#6456 is one known way for a late reliable
reader). The recorder and the Foxglove bridge then destroy it and subscribe again. This is
their shared bookkeeping, and knows nothing of ROS: when each watched topic was last heard, how
many new readers one silence has had, and the node's own stalls, which are its silence, not its
readers'.
"""
from __future__ import annotations

import time

#: a watched stream heard nothing this long (s) with its writers alive: a new reader
STALL_RESUBSCRIBE_S = 1.0
#: new readers for one silence, one a ``STALL_RESUBSCRIBE_S`` apart; then it is left alone until heard
RESUBSCRIBE_TRIES = 5


class SilenceWatch:
    """The silences of a node's watched readers.

    Parameters
    ----------
    silence_s : float
        How long (s, on ``clock``) a topic may be unheard before it is reported silent.
    tries : int
        New readers one silence gets; after the last, the topic is left alone until heard again
        (an idle writer is not a broken reader).
    clock : callable
        Seconds, monotonic.
    """

    def __init__(self, silence_s: float = STALL_RESUBSCRIBE_S, tries: int = RESUBSCRIBE_TRIES,
                 clock=time.monotonic):
        self.silence_s = silence_s
        self.max_tries = tries
        self.clock = clock
        self.last_heard: dict[str, float | None] = {}   # topic -> when last heard (or watched from); None: left alone
        self.tries: dict[str, int] = {}
        self._checked_s: float | None = None

    def heard(self, topic: str) -> None:
        """A sample came: the topic's silence, if any, is over."""
        self.last_heard[topic] = self.clock()
        self.tries[topic] = 0

    def watch(self, topic: str) -> None:
        """A new reader: silent from now on unless it hears something (its tries are kept)."""
        self.last_heard[topic] = self.clock()

    def forget(self, topic: str) -> None:
        self.last_heard.pop(topic, None)
        self.tries.pop(topic, None)

    def silent(self) -> list[tuple[str, float]]:
        """The topics unheard for ``silence_s`` or more, with how long (s).

        None at all when the node did not call this for ``silence_s`` (frozen, starved of a
        core): the silence is its own, and DDS has not yet had the chance to deliver what it
        holds. The watch starts again from now: a reader replaced at once dropped what the
        writers were about to re-send (a recorder frozen 2 s beside a replay kept 4 of 2 167
        messages)."""
        now = self.clock()
        checked, self._checked_s = self._checked_s, now
        if checked is not None and now - checked > self.silence_s:
            for topic, last in self.last_heard.items():
                if last is not None:
                    self.last_heard[topic] = now
            return []
        return [(t, now - last) for t, last in self.last_heard.items()
                if last is not None and now - last >= self.silence_s]

    def tried(self, topic: str) -> int:
        """One more new reader for ``topic``'s silence; which try it was. The next is due a
        ``silence_s`` later, and after the last none until the topic is heard again."""
        n = self.tries[topic] = self.tries.get(topic, 0) + 1
        self.last_heard[topic] = self.clock() if n < self.max_tries else None
        return n

    def spared(self, topic: str) -> None:
        """Samples were waiting after all (the node was behind, the reader fine): no try spent."""
        self.tries[topic] = 0
