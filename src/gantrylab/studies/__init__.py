"""Studies: jobs that combine the layers below (the paper's analyses, tuning, the comparison, sweeps, the cross-check).

They may import base, model, control, sim and fast, and write no figures
(the plotting layer draws their results, the app layer writes files).
"""
