"""
The isolators' part of the samples on a thread of its own, so that no fault flag waits for it.

Around an alarm each joint's isolator judges its hypotheses in blocks, and starts over its
buffer when an alarm begins (tens of milliseconds of array work, ``docs/method.md``). In the
message callback that work delayed the messages behind it, and with them the detection of
the next joint's fault. The callback now hands the work over (``MonitorBank.hand_over``) and
goes on; this thread gives it to the isolators in order and then says so to the bank
(``MonitorBank.settle``), which leaves a joint's isolator alone until then. The answers are
those of the callback doing it itself, however late they come (``test/online/test_group.py``).

Two locks: :attr:`IsolationWorker.cond`, which the node holds while it steps the banks and
hands work over and which settling takes (so a bank is never stepped while it is told its
work is done), and :attr:`IsolationWorker.lock`, held while an isolator works, for whatever
reads the isolators elsewhere.
"""
from __future__ import annotations

import collections
import threading

__all__ = ["IsolationWorker"]


class IsolationWorker:
    """
    Runs handed-over isolation work, batch by batch, in the order given.

    Parameters
    ----------
    after_batch : callable
        Called as ``after_batch(stamp_s, joints)`` after each batch, with :attr:`lock`
        held: what the batch's joints' isolation changed is published from here.
    report : callable
        Called with a message when a batch failed (the thread goes on with the next).

    """

    def __init__(self, after_batch, report):
        self.cond = threading.Condition(threading.RLock())
        self.lock = threading.Lock()
        self._after_batch, self._report = after_batch, report
        self._queue = collections.deque()
        self._pending = 0  # batches put and not yet done
        self._stop = False
        self.batches = 0
        self._thread = threading.Thread(target=self._run, name="sea_isolation", daemon=True)
        self._thread.start()

    def put(self, work: list, stamp_s: float, joints) -> None:
        """
        Queue one message's work: ``[(bank, items)]`` from ``MonitorBank.hand_over``.

        ``joints``: the names whose isolation the message can have changed (even with no
        items, their suspects are looked at after the work queued before); None: all.
        """
        with self.cond:
            if self._stop or not self._thread.is_alive():  # (late, at a shutdown: here)
                self._pending += 1
                self._do(work, stamp_s, joints)
                return
            self._queue.append((work, stamp_s, joints))
            self._pending += 1
            self.cond.notify_all()

    def wait_idle(self) -> None:
        """Return once everything put so far is done (the caller may hold :attr:`cond`)."""
        with self.cond:
            while self._pending:
                if not self._thread.is_alive():  # (it cannot end with work queued; if it did)
                    while self._queue:
                        self._do(*self._queue.popleft())
                    return
                self.cond.wait(timeout=1.0)

    @property
    def pending(self) -> int:
        """Return the batches put and not yet done."""
        return self._pending

    def stop(self) -> None:
        """Finish what is queued and end the thread."""
        with self.cond:
            self._stop = True
            self.cond.notify_all()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=10.0)

    def _run(self) -> None:
        while True:
            with self.cond:
                self.cond.wait_for(lambda: self._queue or self._stop)
                if not self._queue:
                    return
                batch = self._queue.popleft()
            self._do(*batch)

    def _do(self, work: list, stamp_s: float, joints) -> None:
        """Take one batch; whatever fails, settle it, so that no bank waits for ever."""
        try:
            with self.lock:
                for bank, items in work:
                    for item in items:
                        try:
                            bank.isolate(item)
                        except Exception as exc:  # noqa: BLE001 (the others go on)
                            self._failed(stamp_s, exc)
                            bank.recover(item)
                try:
                    self._after_batch(stamp_s, joints)
                except Exception as exc:  # noqa: BLE001
                    self._failed(stamp_s, exc)
        finally:
            with self.cond:
                for bank, items in work:
                    for item in items:
                        bank.settle(item)
                self._pending -= 1
                self.batches += 1
                self.cond.notify_all()

    def _failed(self, stamp_s: float, exc: Exception) -> None:
        try:
            self._report(f"isolation failed on a sample stamped {stamp_s:.6f} s: "
                         f"{type(exc).__name__}: {exc}")
        except Exception:  # noqa: BLE001 (a report that fails must not end the thread)
            pass
