"""Robust scale estimates: the one factor that turns a median absolute deviation into sigma.

For normally distributed data the median of ``|x - median(x)|`` is
``Phi^-1(3/4) sigma = 0.6745 sigma``, so ``sigma = MAD_TO_SIGMA * MAD``. Every
robust noise level and outlier threshold in coretray (identification, tracking)
uses this constant.
"""

#: sigma per median absolute deviation of normal data, 1 / Phi^-1(3/4) (1; to four digits).
MAD_TO_SIGMA = 1.4826
