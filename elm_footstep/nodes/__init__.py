"""ROS 2 nodes of elm_footstep: thin rclpy adapters over the plain-Python core (rclpy lives only here).

Each node module declares its parameters as a table (``common.Param``) and its ``main()`` runs
``common.run_node``: ``--help`` answered before rclpy is imported, params files checked before
``rclpy.init``, clean shutdown on Ctrl-C / SIGTERM. The executables are the console scripts listed
in setup.py (``ros2 run elm_footstep NAME``, or ``NAME`` on PATH after ``pip install``).
"""
