"""``aisra-train``: fit, evaluate, tune and export the policy network (desktop).

May import: ``aisra``, ``data_tools`` (the dataset format), the standard library and the desktop
libraries (torch, scikit-learn, pandas, joblib, dask, matplotlib, onnx).
"""
