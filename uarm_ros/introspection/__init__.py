"""The ``ros2`` verbs users reach for, where no ``ros2`` CLI is installed (rclpy only):
``python -m uarm_ros.topic list|echo|hz|info`` (:mod:`.topic`) and
``python -m uarm_ros.param list|get|set|dump`` (:mod:`.param`); ``bag play`` is in
:mod:`uarm_ros.recording.play`. They work on any ROS 2 graph of the same domain, not only
the UARM's."""
