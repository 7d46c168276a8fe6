"""Moiré visibility: the eye's contrast sensitivity, the moiré components of a scene's retinal intensity, and the
CSF-weighted visibility the optimizer minimises."""
