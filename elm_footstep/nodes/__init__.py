"""ROS 2 nodes of elm_footstep: thin rclpy adapters over the plain-Python core (rclpy lives only here).

Each node module (``sim``, ``policy``, ``record``, ``replay``, ``teleop``, ``trainer``) declares its
parameters as a table (``common.Param``) and its ``main()`` runs ``common.run_node``: ``--help``
answered before rclpy is imported, params files checked before ``rclpy.init``, clean shutdown on
Ctrl-C / SIGTERM. The node class itself (``class SimBridge(Node)`` ...) is in ``<name>_node.py``,
which imports rclpy and the message types and is imported only when the node is built. The
executables are the console scripts listed in setup.py (``ros2 run elm_footstep NAME``, or ``NAME``
on PATH after ``pip install``).
"""
