"""MCAP logs of hippojax runs: write, read, salvage (foxglove JSON or ROS 2), for studies, the viewer and the runtime.

``write_run(path, record)`` writes a RunRecord; ``read_run(path)`` gives it back exactly;
``read_topics(path)`` returns NumPy arrays per topic; ``McapLogWriter`` is the incremental writer
(time-based flush, for the on-vehicle runtime and live runs); ``salvage(in, out)`` rescues a file
cut short; ``stream_rollout(step, state, steps, log)`` simulates in jitted chunks and logs each
finished chunk on a background thread while the next one runs (``world_logger`` logs the swarm
world's step). Topics and frames: see ``hippojax/log/_writer.py``. This package imports no jax at
import time.
"""

from hippojax.log._reader import McapReadError as McapReadError
from hippojax.log._reader import has_summary as has_summary
from hippojax.log._reader import iter_messages as iter_messages
from hippojax.log._reader import read_run as read_run
from hippojax.log._reader import read_topics as read_topics
from hippojax.log._record import Body as Body
from hippojax.log._record import RunRecord as RunRecord
from hippojax.log._record import Sphere as Sphere
from hippojax.log._salvage import salvage as salvage
from hippojax.log._schemas import FOXGLOVE_SCHEMAS as FOXGLOVE_SCHEMAS
from hippojax.log._schemas import ROS2_MSGDEFS as ROS2_MSGDEFS
from hippojax.log._stream import stream_rollout as stream_rollout
from hippojax.log._stream import world_logger as world_logger
from hippojax.log._writer import WORLD_FROM_NED_XYZW as WORLD_FROM_NED_XYZW
from hippojax.log._writer import McapLogWriter as McapLogWriter
from hippojax.log._writer import specific_force as specific_force
from hippojax.log._writer import write_run as write_run

__all__ = [
    "Body",
    "FOXGLOVE_SCHEMAS",
    "McapLogWriter",
    "McapReadError",
    "ROS2_MSGDEFS",
    "RunRecord",
    "Sphere",
    "WORLD_FROM_NED_XYZW",
    "has_summary",
    "iter_messages",
    "read_run",
    "read_topics",
    "salvage",
    "specific_force",
    "stream_rollout",
    "world_logger",
    "write_run",
]
