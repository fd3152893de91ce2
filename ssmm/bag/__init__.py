"""ROS 2 bags in and out (rosbags, no ROS installation).

``export.py``    a log (CSV) -> a bag of nav_msgs/Odometry, sensor_msgs/JointState, sensor_msgs/Imu
``messages.py``  typestore, stamps, fast serialisation of fixed-layout messages
``topic_map.py`` the map file: topics, message types, field paths, frames, units (default_map.toml)
``read.py``      the mapped streams of a bag, validated
``cdr.py``       batch decoding of messages that share a layout (the deserialiser is the fallback)
``resample.py``  onto one uniform grid (slerp for the attitude); dropped messages, gaps, clock jumps
``importer.py``  the streams as the measured-log table, in the log's frames
``source.py``    a bag where a log is expected (ssmm residual / identify / view): registered
                 below as a log source of ssmm/data/log_source.py when this package is imported
``cli.py``       ``ssmm bag export``, ``ssmm bag import``
"""
from __future__ import annotations

from ..data.log_source import LogSource, register
from .read import is_bag


def _csv_text(path, topic_map, model):
    from .source import bag_log_text  # lazy: the importer's modules only when a bag is read
    return bag_log_text(path, topic_map, model)


register(LogSource("ROS 2 bag", is_bag, _csv_text, takes_map=True))
