"""The on-line ECP of a whole fleet in one compiled call per step.

Each bus keeps its :class:`ecp.OnlineECP` (the public API, the per-bus object the
co-simulation's trip records and dispatchers read); :class:`FleetECP` holds their state rows
in one matrix (each predictor's state becomes a view of its row) and updates all buses given
with one call of :func:`ecp._step_kernel.fleet_step`: the same operations as each
predictor's own :meth:`~ecp.OnlineECP.update`, in the same order, so the same bits.
"""
from __future__ import annotations

from typing import Optional

import numpy as np
from numba import njit, types
from numba.typed import List

from . import _step_kernel as K
from .errors import InputError
from .online import OnlineECP, _no_mass_error

# the tables the kernel only reads may be read-only arrays (a LossMap's cells are)
_TABLE = types.Array(types.float64, 2, "A", readonly=True)
_BUFFER = types.float64[:]
#: values per row of :meth:`FleetECP.estimates` (the fields of ECPEstimate)
N_ESTIMATE = K.O_FLAGS + 1 - K.O_TIME


class FleetECP:
    """Predictors of many buses, stepped together.

    Parameters
    ----------
    capacity : slots allocated at first [-]; the matrices grow as buses are attached.

    Notes
    -----
    A slot is taken by :meth:`attach` (a trip starts) and freed by :meth:`detach` (it ends);
    :meth:`update` steps the slots given, with the buses' signals as arrays. A predictor
    that :meth:`supports` rejects (a loss that is not a LossMap, or a route with geometry but
    no GPS fit) is updated on its own by the caller.
    """

    def __init__(self, capacity: int = 16) -> None:
        if not (isinstance(capacity, int) and capacity > 0):
            raise InputError(f"FleetECP.capacity: must be an int > 0, got {capacity!r}")
        self._ecps: list[Optional[OnlineECP]] = [None] * capacity
        self._free = list(range(capacity - 1, -1, -1))  # pop() takes the lowest slot
        self._states = np.zeros((capacity, K.N_STATE))
        self._consts = np.zeros((capacity, K.N_CONST))
        self._routes, self._frees, self._segs, self._cells = (List.empty_list(_TABLE)
                                                              for _ in range(4))
        self._sufs = List.empty_list(_BUFFER)
        self._append_empty(capacity)

    @staticmethod
    def supports(ecp: OnlineECP) -> bool:
        """Can ``ecp`` be stepped here (its lon/lat update is the compiled one)?"""
        return type(ecp) is OnlineECP and ecp._compiled_lonlat

    def attach(self, ecp: OnlineECP) -> int:
        """Take a slot for ``ecp`` (its state moves into the fleet's matrix); returns it."""
        if not self.supports(ecp):
            raise InputError("FleetECP.attach: this predictor needs its own update (its loss is "
                             "not a LossMap, or its route has geometry but no GPS fit)")
        if any(e is ecp for e in self._ecps):
            raise InputError("FleetECP.attach: this predictor is already attached")
        if not self._free:
            self._grow()
        k = self._free.pop()
        self._states[k] = ecp._st
        self._consts[k] = ecp._c
        _put_tables(self._routes, self._frees, self._segs, self._cells, self._sufs, k,
                    ecp._route_rows, ecp._free_rows, ecp._seg_rows, ecp._kernel_loss[0], ecp._suf)
        ecp._bind_state(self._states[k])
        self._ecps[k] = ecp
        return k

    def detach(self, slot: int) -> OnlineECP:
        """Free ``slot``; its predictor keeps a copy of its state and works on its own."""
        ecp = self._ecp(slot, "detach")
        ecp._bind_state(self._states[slot].copy())
        self._ecps[slot] = None
        self._free.append(slot)
        return ecp

    def ecp(self, slot: int) -> OnlineECP:
        """The predictor in ``slot``."""
        return self._ecp(slot, "ecp")

    def update(self, slots: np.ndarray, time_s: float, lon_deg, lat_deg, speed_mps, voltage_v,
               current_a, mass_ecas_kg, standstill, kneeling, pedal_pressed) -> None:
        """Feed one sample to the predictors in ``slots``, as each one's
        :meth:`~ecp.OnlineECP.update` (signals as arrays in the order of ``slots``, units
        as there); their ``.last`` holds the estimates. Raises as the first predictor
        whose update would raise (those after it in ``slots`` are not updated)."""
        slots = np.asarray(slots, dtype=np.int64)
        f = [np.asarray(a, dtype=float) for a in (lon_deg, lat_deg, speed_mps, voltage_v,
                                                 current_a, mass_ecas_kg)]
        b = [np.asarray(a, dtype=bool) for a in (standstill, kneeling, pedal_pressed)]
        if any(a.shape != slots.shape for a in f + b):
            raise InputError(f"FleetECP.update: every signal needs one value per slot "
                             f"({slots.size})")
        failed = K.fleet_step(slots, float(time_s), *f, *b, self._states, self._consts,
                              self._routes, self._frees, self._segs, self._cells, self._sufs)
        if failed >= 0:
            raise _no_mass_error(float(f[5][failed]))

    def estimates(self, slots: np.ndarray) -> np.ndarray:
        """The latest outputs of ``slots`` as rows (time, point, distance, offset, speed,
        mass, consumed, remaining, trip energy, time left, flags: the fields of
        :class:`ecp.online.ECPEstimate`, SI units), one copy."""
        return self._states[np.asarray(slots, dtype=np.int64), K.O_TIME:K.O_FLAGS + 1]

    # ------------------------------------------------------------------ internals
    def _ecp(self, slot: int, what: str) -> OnlineECP:
        e = self._ecps[slot] if 0 <= slot < len(self._ecps) else None
        if e is None:
            raise InputError(f"FleetECP.{what}: slot {slot!r} holds no predictor")
        return e

    def _grow(self) -> None:
        """Double the slots; the attached predictors' views move to the new matrix."""
        old = len(self._ecps)
        self._states = np.concatenate([self._states, np.zeros((old, K.N_STATE))])
        self._consts = np.concatenate([self._consts, np.zeros((old, K.N_CONST))])
        for k, e in enumerate(self._ecps):
            if e is not None:
                e._bind_state(self._states[k])
        self._append_empty(old)
        self._ecps += [None] * old
        self._free = list(range(2 * old - 1, old - 1, -1))

    def _append_empty(self, n: int) -> None:
        """``n`` more free slots in the typed lists (placeholders until attached)."""
        _append_placeholders(self._routes, self._frees, self._segs, self._cells, self._sufs, n,
                             np.zeros((7, 0)), np.zeros((1, 4)), np.zeros(1))


# A typed list's item set from Python costs about 1 ms (numba boxes and dispatches per call):
# five per attached trip made FleetECP.attach 6 ms, and a 226-bus engine's placeholders 1 s to
# build. Inside one compiled call each costs nanoseconds.
@njit(cache=True)
def _put_tables(routes, frees, segs, cells, sufs, k, route, free, seg, cell, suf):
    routes[k] = route
    frees[k] = free
    segs[k] = seg
    cells[k] = cell
    sufs[k] = suf


@njit(cache=True)
def _append_placeholders(routes, frees, segs, cells, sufs, n, empty_2d, cell, empty_1d):
    for _ in range(n):
        routes.append(empty_2d)
        frees.append(empty_2d)
        segs.append(empty_2d)
        cells.append(cell)
        sufs.append(empty_1d)
