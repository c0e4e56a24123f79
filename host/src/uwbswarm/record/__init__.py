"""The daemon's MCAP logs: recording, reading back (also after a crash), replay and plots.

- `Recorder(path, drone_id=..., flush_every_s=...)`: JSON messages on the topics of `TOPICS`,
  each with its JSON Schema (ours uwbswarm.*, Foxglove's foxglove.* so Foxglove draws them).
- `read_log(path)` → `LogContents`: every message up to the last complete chunk, and how much
  was recovered.
- `foxglove`: builders of the Foxglove messages (SceneUpdate, PoseInFrame, LocationFix, Log).
- `replay`, `plot`: what `uwbswarm replay` and `uwbswarm plot` do.
"""

from uwbswarm.record.reader import LogContents, LogError, LogMessage, SchemaInfo, read_log
from uwbswarm.record.schemas import TOPICS, Topic
from uwbswarm.record.writer import Recorder

__all__ = ["TOPICS", "LogContents", "LogError", "LogMessage", "Recorder", "SchemaInfo", "Topic",
           "read_log"]
