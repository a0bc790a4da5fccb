"""rosbag2 bags (storage ``mcap``, metadata version 9) without rosbag2 and without rclpy
(a subprocess test imports every module here and checks that rclpy stays out).

- :mod:`.files`       where a bag's MCAP file is (the one locator of the project)
- :mod:`.writer`      :class:`~.writer.BagWriter`: the bag folder, the MCAP file, metadata.yaml
- :mod:`.definitions` full ``ros2msg`` definitions and RIHS01 hashes from the interface files
- :mod:`.recover`     a finished bag from a killed recorder's file
- :mod:`.replay`      :class:`~.replay.Player`: a bag's messages on their recorded timing

The node shells are :mod:`biped_controller.nodes.recorder_node` and
:mod:`biped_controller.nodes.replay_node`; the benchmarks are in
:mod:`biped_controller.app.bench`.
"""
