"""``aisra-extract``: ROS bags to a labelled dataset, and writing bags (desktop).

Reading bags (``bagread``), label sources (``labelsource``), scan collection (``scans``), splits
(``split``), tables (``tables``), the dataset format (``dataset_format``), the extraction itself
(``extract``) and its command line (``cli``), the progress bars of every tool (``progress``);
``bagwrite`` writes real bags with rosbags.

May import: ``aisra``, the standard library and the desktop libraries (rosbags, pandas, pyarrow,
scikit-learn, tqdm).
"""
