"""A local Ray that stays on the loopback interface.

Ray 2.60 turns ``--node-ip-address 127.0.0.1`` (and ``ray.init(_node_ip_address="127.0.0.1")``)
into the machine's routable address, so a "local" Ray binds its GCS, raylet and dashboard agent
there. Its single-node mode (the one Ray uses on Windows and macOS, switched on by
RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0) keeps every server on 127.0.0.1; worker nodes cannot join
such a head, which is what a laptop or test run wants. A cluster (``--address``, ``ray job
submit``) is left alone.
"""

from __future__ import annotations

import os
from typing import Any

LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
"""For ``ray start --head`` and the processes a local Ray starts: stay on 127.0.0.1."""


def loopback_only() -> None:
    """Make this process's next local Ray (and the processes it starts) bind to 127.0.0.1."""
    os.environ.update(LOOPBACK_ENV)
    from ray._private import ray_constants  # read at import time; this process imported it already

    ray_constants.ENABLE_RAY_CLUSTER = False


def init_local(num_cpus: int, **kwargs: Any) -> None:
    """``ray.init`` of a new local Ray with ``num_cpus``, no dashboard, on 127.0.0.1."""
    import ray

    loopback_only()
    # address "local": a new Ray of its own, even where `ray start` left a cluster to join
    ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, _node_ip_address="127.0.0.1", **kwargs)
