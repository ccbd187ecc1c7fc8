"""AISRA's robot core: what runs on the robot, and what every other layer builds on.

Scan preprocessing (``scan``), the drive classes (``labels``), the model artifact (``artifact``),
the onnxruntime policy (``policy``), the safety-layered decision (``control``) and the shapes it
looked at (``safety_geometry``: the node's RViz markers, the simulator's snapshots), stamps, the
error type, atomic file writing and the command-line runner.

May import: the standard library, numpy and onnxruntime; nothing else, not even lazily (a test
parses every import). Every other top-level package may import it.
"""

__version__ = "0.1.0"
