"""Lockstep flow control between the plant and the nodes that collect a run (ROS-free).

A lockstep plant runs as fast as its controller answers. Its readers that only collect (the
recorder, a launcher that keeps the samples itself) are not in that loop: starved of CPU on a
loaded machine, one falls behind, and a reliable writer that keeps the last N samples
(``RELIABLE_1K``: 1000) drops the oldest ones it has not delivered. rclpy's
``Publisher.wait_for_all_acked`` would say when they are delivered, but Fast DDS acknowledges on
its heartbeat, every 3 s by default, which is no pace for a loop of thousands of steps a second.

So the collectors say themselves how far they are: each publishes, on ``plant/collected``, the
last step it has taken of every stream of the run it keeps (:data:`PACED_STREAMS`: the joint
states, the desired state, the true state; the oldest of their last stamps), and the plant
does not publish step k while a collector it was told to wait for (``plant.collectors``) has
taken none after step ``k - collect_window``. With the window below the writers' history, no
collected sample is ever dropped, and the run's arithmetic is unchanged (only its pace).

The desired state is in the acknowledgement as well as the joint states: the trajectory node is
another process, and under load its last sample can reach a collector well after the plant's
last state. A collector that said "taken" for the joint states alone let the run end without it
(CI: a launcher that drained for 0.2 s after the last joint state kept 10000 of 10001).
"""
from __future__ import annotations

__all__ = ["parse_collectors", "CollectorWatermarks", "TakenStamps", "PACED_STREAMS"]

# the streams of a lockstep run a collector keeps and acknowledges (keys of topics.TOPICS): a
# step is taken when the last of them has arrived (the true state: where the plant publishes it)
PACED_STREAMS = ("joint_states", "desired", "true_state")


def parse_collectors(text: str) -> tuple:
    """``"recorder, ridc_experiment"`` -> ``("recorder", "ridc_experiment")``; "" -> ()."""
    names = tuple(n.strip() for n in str(text).split(","))
    return tuple(n for n in names if n)


class CollectorWatermarks:
    """The last step each named collector has taken, and whether step ``k`` may be published.

    ``names``: the collectors to wait for (none: never holds); ``window``: steps the plant may
    run ahead of the slowest; ``dt_ns``: the control period [ns], which turns a stamp into a
    step (lockstep stamps are ``k * dt_ns``)."""

    def __init__(self, names, window: int, dt_ns: int):
        self.window, self.dt_ns = int(window), int(dt_ns)
        self.taken = {name: -1 for name in names}   # -1: none taken yet

    def acknowledge(self, name: str, stamp_ns: int) -> bool:
        """Record that ``name`` has taken the state stamped ``stamp_ns``; False (ignored) for a
        node not waited for. A watermark never moves back (a late message of an older one)."""
        if name not in self.taken:
            return False
        step = int(stamp_ns) // self.dt_ns
        if step > self.taken[name]:
            self.taken[name] = step
        return True

    def behind(self, k: int) -> list:
        """The collectors too far behind for step ``k`` to be published, slowest first."""
        late = [(step, name) for name, step in self.taken.items() if k - step > self.window]
        return [name for _, name in sorted(late)]

    def may_publish(self, k: int) -> bool:
        """Whether no collector is more than the window behind step ``k`` (once per step: no
        list, no sort, unlike :meth:`behind`)."""
        return all(k - step <= self.window for step in self.taken.values())

    def have_taken(self, k: int) -> bool:
        """Whether every collector has taken step ``k`` (the run's last, before the plant ends)."""
        return all(step >= k for step in self.taken.values())

    def describe(self) -> str:
        """Each collector and its last step, for an error message."""
        return ", ".join(f"{name} at step {step}" if step >= 0 else f"{name} (nothing yet)"
                         for name, step in self.taken.items())


class TakenStamps:
    """A collector's side: the last stamp [ns] it has taken of each stream, and :meth:`taken`,
    the oldest of them: the step every stream it has seen has reached. A stream counts from its
    first sample on (the true state exists only where the plant's sensor is not ideal)."""

    def __init__(self):
        self.last = {}   # {stream: its last stamp [ns]}

    def note(self, stream, ns: int):
        """``stream``'s sample stamped ``ns`` [ns] is taken (an older one changes nothing)."""
        if ns > self.last.get(stream, -1):
            self.last[stream] = ns

    def taken(self):
        """The stamp [ns] all streams seen have reached, or None before the first sample."""
        return min(self.last.values()) if self.last else None
