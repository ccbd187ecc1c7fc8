"""AISRA's shared core: scan preprocessing, the drive-class schema and the model artifact format.

Everything in this package runs on the robot, so it needs numpy (and onnxruntime for the policy)
and nothing heavier.
"""

__version__ = "0.1.0"
