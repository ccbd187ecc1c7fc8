"""``aisra-sim`` and ``make demo``: a 2D LiDAR simulator and the whole pipeline without a robot.

Occupancy-grid worlds, a diff-drive robot, an LDS-01-like laser, scripted and baseline drivers;
it records demonstration bags, scores a policy in closed loop (in process through
:class:`aisra.control.Controller`, or through the real node over DDS), benchmarks drivers over a
suite of generated worlds with walkers (``suite``), and ``demo`` runs record → extract → train →
DAgger → drive → suite.

May import: ``aisra``, ``ros_nodes`` (its parameter table), ``data_tools``, ``training``,
``harness``, the standard library and the desktop libraries (numpy, scipy, pillow, pyyaml,
matplotlib, tqdm; joblib and dask/distributed for running the benchmark suite's episodes in
parallel).
"""
