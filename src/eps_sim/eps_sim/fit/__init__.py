"""Fitting the model to recordings and validating it against them (``eps-sim fit``, ``eps-sim validate``)."""
