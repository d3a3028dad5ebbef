"""
Several joints' monitors stepped at one stamp in one compiled call.

The joints of a robot complete a frame together (one stamp for all). :class:`MonitorBank`
packs their monitors into one state vector (:func:`~.kernel.pack_many`) and runs the compiled
step over all of them in one call (:func:`~.kernel.step_joints`), so a frame costs one call
from Python, not one per joint. Each monitor keeps its own :meth:`~.monitor.JointMonitor.step`
on the same state, and the objects still take the samples the compiled step refuses: the
answers are those of :meth:`~.monitor.JointMonitor.step` for each joint.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel

__all__ = ["MonitorBank", "row"]


def row(columns, k: int) -> dict:
    """Return monitor ``k``'s readings (signal -> value) of ``columns`` (signal -> values)."""
    return {s: x[k] for s, x in columns.items()}


class MonitorBank:
    """
    Joint monitors stepped together.

    Parameters
    ----------
    monitors : sequence of JointMonitor
        Their isolators' buffers must be of one size (one configuration's settings); otherwise,
        or without the compiled step, each monitor steps alone.

    """

    def __init__(self, monitors):
        self.monitors = list(monitors)
        self._packed = None
        ok = self.monitors and all(m._packed is not None for m in self.monitors)
        if ok and len({m.isolator._ring._size for m in self.monitors}) == 1:
            self._packed = kernel.pack_many(self.monitors)
            n_in = max(len(m.inputs) for m in self.monitors)
            n_ch = max(m.out_rows for m in self.monitors)
            n = len(self.monitors)
            self._x = np.zeros((n, n_in))
            self._have = np.ones((n, n_in), dtype=np.uint8)
            self._partial = [False] * n  # whether a row of _have has zeros
            self._quiet = np.full(n, -1, dtype=np.int64)
            self._out = np.zeros((n, n_ch, 7))
            self._codes = np.zeros(n, dtype=np.int64)
        # One order of inputs for all: a frame's readings go in by column (step_columns).
        orders = {m.inputs for m in self.monitors}
        self.inputs = orders.pop() if len(orders) == 1 else None
        self._have_cols = None  # the inputs given in the last step_columns, as a tuple
        self._step = None

    def step(self, t: float, samples) -> list:
        """
        One stamp of the monitors given a sample.

        Parameters
        ----------
        t : float
            Stamp [s].
        samples : sequence
            Per monitor, its readings (signal -> value, as
            :meth:`~.monitor.JointMonitor.step` takes them), or None for no sample.

        Returns
        -------
        list
            Per monitor, what :meth:`~.monitor.JointMonitor.step` returns, or None.

        """
        if self._packed is None or (self._step is None and not self._compile()):
            return [None if v is None else m.step(t, v) for m, v in zip(self.monitors, samples)]
        x, have, quiet = self._x, self._have, self._quiet
        for j, (m, values) in enumerate(zip(self.monitors, samples)):
            if values is None:
                quiet[j] = -1
                continue
            self._partial[j] = m.fill_inputs(values, x[j], have[j], self._partial[j])
            quiet[j] = m.isolation_quiet()
        self._have_cols = None  # rows of ``have`` written here: step_columns rewrites them
        S, P, G, starts, rings = self._packed
        self._step(S, P, G, starts, rings, float(t), x, have, quiet, self._out, self._codes)
        result = []
        for j, (m, values, code) in enumerate(zip(self.monitors, samples,
                                                  self._codes.tolist())):
            if code < 0:
                result.append(None)
            elif code == 1:
                result.append(m._step_objects(t, values))
            else:
                result.append(m.compiled_outputs(t, values, self._out[j].tolist(), code))
        return result

    def step_columns(self, t: float, columns, slots) -> list:
        """
        One stamp of the monitors in ``slots``, given their readings by signal.

        The same as :meth:`step` with ``samples[k] = {s: columns[s][k] for s in columns}`` for
        ``k`` in ``slots`` and None elsewhere, without a mapping per monitor: the readings go
        into the compiled step's rows a signal at a time.

        Parameters
        ----------
        t : float
            Stamp [s].
        columns : dict
            Signal -> sequence of one value per monitor (any value in the slots not stepped).
        slots : sequence of int
            The monitors given this sample, in increasing order.

        Returns
        -------
        list
            Per monitor, what :meth:`~.monitor.JointMonitor.step` returns, or None.

        """
        inputs = self.inputs
        if self._packed is None or inputs is None or (self._step is None
                                                      and not self._compile()):
            return self.step(t, self._samples(columns, slots))
        x, have, quiet, monitors = self._x, self._have, self._quiet, self.monitors
        given = tuple(s in columns for s in inputs)
        if given != self._have_cols:  # which inputs a frame carries rarely changes
            have[:, :len(inputs)] = given
            self._have_cols = given
            self._partial = [not all(given)] * len(monitors)
        nan = [math.nan] * len(monitors)
        x[:, :len(inputs)] = np.array([columns.get(s, nan) for s in inputs]).T
        quiet[:] = -1
        for k in slots:
            quiet[k] = monitors[k].isolation_quiet()
        S, P, G, starts, rings = self._packed
        self._step(S, P, G, starts, rings, float(t), x, have, quiet, self._out, self._codes)
        codes, out = self._codes.tolist(), self._out.tolist()
        result = [None] * len(monitors)
        for k in slots:
            m, code = monitors[k], codes[k]
            if code == 1:  # refused: the objects take it
                result[k] = m._step_objects(t, row(columns, k))
            else:
                result[k] = m.compiled_outputs(t, lambda k=k: row(columns, k), out[k], code)
        return result

    def _samples(self, columns, slots) -> list:
        samples = [None] * len(self.monitors)
        for k in slots:
            samples[k] = row(columns, k)
        return samples

    def _compile(self) -> bool:
        self._step = kernel.compiled_many()
        if self._step is None:
            self._packed = None
        return self._step is not None
