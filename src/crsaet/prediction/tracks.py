"""Temporary alias of :mod:`crsaet.belief.tracks` for prediction/figures.py.

That module leaves prediction/ when the prediction-accuracy study moves onto the simulator
(issue 10, "One simulator"); until then it imports ``Tracks`` from here. Delete this module
with it.
"""

from crsaet.belief.tracks import Tracks

__all__ = ["Tracks"]
