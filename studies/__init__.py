"""The studies: code whose job is a measurement in the docs, not a feature of the product.

Each module drives one study and prints (or writes) the figures a table or a plot of the docs
quotes; ``python -m studies.<module> --help`` says how. What is here was measured and not
shipped, or only measures what is shipped:

- :mod:`studies.forward_model`, :mod:`studies.forward_eval`: the learned forward models of the
  laser (reservoir with ridge or RLS readout, a small network; on the copy or the rigid base)
  against the copy and rigid baselines, in simulation and on real recordings
  (docs/reference/node.md, "Riding through a laser dropout": no learned model beat
  ``forward_rigid``; the node ships ``forward_model: rigid``);
- :mod:`studies.laser_outages`: whole-laser dropouts in the closed loop, the watchdog against
  riding through them;
- :mod:`studies.collision_diag`: what a model commanded and saw before each collision;
- :mod:`studies.temporal_table`: every model kind on the same block folds
  (docs/reference/training.md);
- :mod:`studies.masked_accuracy`: a model's test predictions under a real laser's invalid returns.

May import: anything (every package of the project and any installed library; the ``sim`` extra
installs what it needs). Nothing imports it: no product package (``aisra``, ``ros_nodes``,
``data_tools``, ``training``, ``sim``, ``benchmarks``, ``harness``) may import ``studies``
(tests/test_layers.py).
"""
