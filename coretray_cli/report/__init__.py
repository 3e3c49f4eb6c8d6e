"""Figures and animation that mirror the paper's Figs. 3 and 4.

Each figure is a library function ``make_<figure>(inputs..., path) -> Path``
(plus any numbers it computes); :func:`coretray_cli.report.build.build_report`
makes every figure whose inputs are given. Rendering uses matplotlib's Agg
canvas directly (no screen, no global pyplot state).
"""
