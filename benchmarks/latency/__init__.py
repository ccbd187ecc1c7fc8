"""``aisra-bench``: how long the node takes per scan, alone and end to end through ROS 2.

Part 1 (:mod:`.per_scan`) times the scan-to-probabilities path in one process; part 2
(:mod:`.end_to_end`) times LaserScan publish → ``cmd_vel`` back through a real node process.
"""
