"""
The isolators' part of the samples on a thread of its own, so that no fault flag waits for it.

Around an alarm each joint's isolator judges its hypotheses in blocks, and starts over its
buffer when an alarm begins (tens of milliseconds of array work, ``docs/method.md``). In the
message callback that work delayed the messages behind it, and with them the detection of
the next joint's fault. The callback now hands the work over (``MonitorBank.hand_over``) and
goes on; this thread gives it to the isolators in order, and the node then says so to the
bank (``MonitorBank.settle``), which leaves a joint's isolator alone until then. The answers are
those of the callback doing it itself, however late they come (``test/online/test_group.py``).

The thread never touches a bank's own bookkeeping: it hands the batches it has done back, and
the node settles them on its own thread when it next steps the banks
(:meth:`IsolationWorker.settle_done`). So the callback takes no lock a message: with a lock
shared with the thread, the callback lost the interpreter for up to a switch interval each time
the thread held it.
:attr:`IsolationWorker.lock` is held while an isolator works, for whatever reads the isolators
elsewhere; :attr:`IsolationWorker.cond` only wakes a wait for the thread's work.
"""
from __future__ import annotations

import collections
import queue
import threading

__all__ = ["IsolationWorker"]


class IsolationWorker:
    """
    Runs handed-over isolation work, batch by batch, in the order given.

    Every method but the thread's own is called from one thread, the owner's (the node's
    executor): :meth:`put`, :meth:`settle_done`, :meth:`wait_idle`, :meth:`stop`.

    Parameters
    ----------
    after_batch : callable
        Called as ``after_batch(stamp_s, joints)`` after each batch, with :attr:`lock`
        held: what the batch's joints' isolation changed is published from here.
    report : callable
        Called with a message when a batch failed (the thread goes on with the next).

    """

    def __init__(self, after_batch, report):
        self.cond = threading.Condition()
        self.lock = threading.Lock()
        self._after_batch, self._report = after_batch, report
        self._queue = queue.SimpleQueue()
        self._done = collections.deque()  # batches' work done and not yet settled
        self._put = 0  # batches put (written by the owner only)
        self._finished = 0  # batches done (written by the thread only, once it runs)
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
        self._put += 1
        if self._stop or not self._thread.is_alive():  # (late, at a shutdown: here)
            self._do(work, stamp_s, joints)
            self.settle_done()
            return
        self._queue.put((work, stamp_s, joints))

    def settle_done(self) -> None:
        """Tell the banks which of their items the thread has taken (``MonitorBank.settle``)."""
        done = self._done
        while done:
            for bank, items in done.popleft():
                for item in items:
                    bank.settle(item)

    def wait_idle(self) -> None:
        """Return once everything put so far is done and settled."""
        if self._finished < self._put:
            with self.cond:
                while self._finished < self._put:
                    if not self._thread.is_alive():  # (it cannot end with work queued)
                        while True:
                            try:
                                batch = self._queue.get_nowait()
                            except queue.Empty:
                                break
                            if batch is not None:
                                self._do(*batch)
                        break
                    self.cond.wait(timeout=1.0)
        self.settle_done()

    @property
    def pending(self) -> int:
        """Return the batches put and not yet done."""
        return self._put - self._finished

    def stop(self) -> None:
        """Finish what is queued and end the thread."""
        self._stop = True
        self._queue.put(None)
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=10.0)
        self.settle_done()

    def _run(self) -> None:
        while True:
            batch = self._queue.get()
            if batch is None:
                return
            self._do(*batch)

    def _do(self, work: list, stamp_s: float, joints) -> None:
        """Take one batch; whatever fails, hand it back, so that no bank waits for ever."""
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
            self._done.append(work)
            with self.cond:
                self._finished += 1
                self.batches += 1
                self.cond.notify_all()

    def _failed(self, stamp_s: float, exc: Exception) -> None:
        try:
            self._report(f"isolation failed on a sample stamped {stamp_s:.6f} s: "
                         f"{type(exc).__name__}: {exc}")
        except Exception:  # noqa: BLE001 (a report that fails must not end the thread)
            pass
