"""elm_footstep: learned foothold control for the StarlETH quadruped.

The learning side of the package: OP-ELM (kernel pool, MRSR, SLFN model files), the foothold
policy, bags, the offline trainer and the evaluations. Only the node modules import rclpy.
"""
__version__ = "0.1.0"
