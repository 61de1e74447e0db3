"""Recording and the ROS user tools (``send``, ``record``, ``bag``), on rosbags.

- :mod:`.bagfile`: writing raw CDR messages and reading bags (rosbags only).
- :mod:`.info`, :mod:`.export`, :mod:`.plot`: ``bag info``, ``bag export --csv``,
  ``bag plot`` (rosbags and matplotlib only).
- :mod:`.recorder`: :class:`~uarm_ros.recording.recorder.TopicRecorder` and ``record``'s
  main (rclpy); :mod:`.send`: ``send``'s main (rclpy); :mod:`.bagtool`: ``bag``'s main.

This package lies on the ROS side of the project; importing it imports no rclpy until
``recorder`` or ``send`` is imported.
"""

from uarm_ros.recording.bagfile import BagError, BagMessage, BagWriter, read_messages

__all__ = ["BagError", "BagMessage", "BagWriter", "read_messages"]
