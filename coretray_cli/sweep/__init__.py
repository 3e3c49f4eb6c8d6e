"""Design-space sweeps: many tray designs, each through the whole chain, on Dask.

A sweep YAML (:mod:`~coretray_cli.sweep.spec`) names a base tray and walker and the
axes of the sweep; every combination of axis values is one *design*. Each design's
chain (:mod:`~coretray_cli.sweep.chain`) simulates its tray under its tilt, fits the
pelvis path PS to the ball's sagittal x and solves the gait's TL sweep (``chain:
coupled``: it solves the tray on the coupled walker, the ball rolling in it); it runs as one
Dask task (:mod:`~coretray_cli.sweep.execute`) and writes its stage artifacts under
``designs/<key>/``. The rows, one per (design, TL), go into a Parquet table with units
in the field metadata (:mod:`~coretray_cli.sweep.results`).
"""
