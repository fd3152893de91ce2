"""ROS 2 bags in and out (rosbags, no ROS installation).

``export.py``    a log (CSV) -> a bag of nav_msgs/Odometry, sensor_msgs/JointState, sensor_msgs/Imu
``messages.py``  typestore, stamps, fast serialisation of fixed-layout messages
``topic_map.py`` the map file: topics, message types, field paths, frames, units (default_map.toml)
``read.py``      the mapped streams of a bag, validated
``cdr.py``       batch decoding of messages that share a layout (the deserialiser is the fallback)
``resample.py``  onto one uniform grid (slerp for the attitude); dropped messages, gaps, clock jumps
``importer.py``  the streams as the measured-log table, in the log's frames
``source.py``    a bag where a log is expected (ssmm residual / identify)
``cli.py``       ``ssmm bag export``, ``ssmm bag import``
"""
