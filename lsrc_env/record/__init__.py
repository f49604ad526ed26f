"""Recordings of episodes: videos (MP4, GIF) and Foxglove MCAP files.

- :mod:`~lsrc_env.record.video`: :class:`VideoWriter`, frames to MP4 (imageio-ffmpeg) or GIF.
- :mod:`~lsrc_env.record.foxglove_mcap`: :class:`FoxgloveRecorder` (an episode as it runs)
  and :func:`record_measurement_log` (a real scout log), Foxglove's well-known schemas.
- :mod:`~lsrc_env.record.episode`: :func:`run_episode`, scripted or random agents with
  recorders at every step.

``lsrc record`` (``lsrc_env.cli.record``) puts them together. The optional packages (imageio,
imageio-ffmpeg; mcap, mcap-protobuf-support, foxglove-schemas-protobuf) are imported only by
the writer that needs them.
"""

from lsrc_env.record.episode import AGENTS, EpisodeSummary, FrameRecorder, run_episode
from lsrc_env.record.foxglove_mcap import FoxgloveRecorder, record_measurement_log
from lsrc_env.record.video import VIDEO_SUFFIXES, VideoWriter

__all__ = ["AGENTS", "VIDEO_SUFFIXES", "EpisodeSummary", "FoxgloveRecorder", "FrameRecorder",
           "VideoWriter", "record_measurement_log", "run_episode"]
