"""Many simulated flight controllers on consecutive loopback ports, stepped together.

The fleet's true positions are what the emulated radio needs for its node positions, so
`positions_enu_m` gives them as one (N, 3) array in vehicle order.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .copter import SimulatedCopter
from .params import VehicleParams

if TYPE_CHECKING:
    from uwbswarm.geodesy import GeodeticOrigin

FloatArray = npt.NDArray[np.float64]


class Fleet:
    def __init__(self, *, system_ids: Sequence[int], origin: GeodeticOrigin, start_enu_m: npt.ArrayLike,
                 seed: int, params: VehicleParams | Sequence[VehicleParams] | None = None,
                 base_port: int = 0, boot_s: float | Sequence[float] = 0.0,
                 signing_key: bytes | Sequence[bytes | None] | None = None,
                 signing_unix_time_s: float = 1.8e9) -> None:
        """base_port 0: every vehicle gets a free port from the system (see `ports`); otherwise
        vehicle i binds base_port + i."""
        ids = list(system_ids)
        n = len(ids)
        if n == 0:
            raise ValueError("a fleet needs at least one vehicle")
        if len(set(ids)) != n:
            raise ValueError(f"system ids must be distinct, got {ids}")
        starts = np.asarray(start_enu_m, dtype=float)
        if starts.shape != (n, 3):
            raise ValueError(f"start_enu_m must be ({n}, 3) for {n} vehicles, got shape {starts.shape}")
        plist = _per_vehicle(params, n, "params", VehicleParams)
        boots = _per_vehicle(boot_s, n, "boot_s", (int, float))
        keys = [signing_key] * n if signing_key is None or isinstance(signing_key, bytes) \
            else list(signing_key)
        if len(keys) != n:
            raise ValueError(f"signing_key: give one key for all or {n} keys, got {len(keys)}")
        self.vehicles: list[SimulatedCopter] = []
        try:
            for i, sid in enumerate(ids):
                self.vehicles.append(SimulatedCopter(
                    system_id=sid, port=0 if base_port == 0 else base_port + i, origin=origin,
                    start_enu_m=starts[i], params=plist[i], seed=seed, boot_s=float(boots[i]),
                    signing_key=keys[i], signing_unix_time_s=signing_unix_time_s))
        except BaseException:
            self.close()
            raise

    @property
    def ports(self) -> list[int]:
        return [v.port for v in self.vehicles]

    @property
    def system_ids(self) -> list[int]:
        return [v.system_id for v in self.vehicles]

    @property
    def datagrams_sent(self) -> list[int]:
        return [v.datagrams_sent for v in self.vehicles]

    @property
    def datagrams_received(self) -> list[int]:
        return [v.datagrams_received for v in self.vehicles]

    @property
    def positions_enu_m(self) -> FloatArray:
        """True positions, (N, 3), in vehicle order."""
        return np.stack([v.body.p for v in self.vehicles])

    @property
    def velocities_enu_mps(self) -> FloatArray:
        return np.stack([v.body.v for v in self.vehicles])

    @property
    def estimates_enu_m(self) -> FloatArray:
        return np.stack([v.estimate_enu_m for v in self.vehicles])

    def step(self, now_s: float) -> None:
        for v in self.vehicles:
            v.step(now_s)

    def receive_until(self, counts: Sequence[int], timeout_s: float = 2.0) -> None:
        """counts[i]: datagrams vehicle i must have received in total (its link's datagrams_sent)."""
        if len(counts) != len(self.vehicles):
            raise ValueError(f"receive_until needs {len(self.vehicles)} counts, got {len(counts)}")
        for v, c in zip(self.vehicles, counts, strict=True):
            v.receive_until(c, timeout_s)

    def close(self) -> None:
        for v in self.vehicles:
            v.close()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def __len__(self) -> int:
        return len(self.vehicles)

    def __iter__(self) -> Iterator[SimulatedCopter]:
        return iter(self.vehicles)

    def __getitem__(self, index: int) -> SimulatedCopter:
        return self.vehicles[index]


def _per_vehicle(value: object, n: int, name: str, kind: type | tuple[type, ...]) -> list:
    if value is None:
        return [None] * n
    if isinstance(value, kind):
        return [value] * n
    items = list(value)  # type: ignore[call-overload]
    if len(items) != n:
        raise ValueError(f"{name}: give one value for all vehicles or {n} values, got {len(items)}")
    return items
