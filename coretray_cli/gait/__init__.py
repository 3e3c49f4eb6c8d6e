"""Gaits of the pelvis-mass compass walker (paper Sec. VI, eq. 5)."""
