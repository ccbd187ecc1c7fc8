# AISRA laser profile 'clean': no dropouts, no dead sectors, no dark surfaces, no spurious
# returns; the only invalid returns are those of geometry (nothing within range_max, nearer
# than range_min), and the noise is the LaserConfig's (σ = 1 cm). docs/reference/simulator.md
format: aisra-laser-profile/1
name: clean
description: an ideal laser with the LDS-01's layout and noise but no lost returns
model: {}
