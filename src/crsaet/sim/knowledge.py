"""Temporary alias of :mod:`crsaet.belief.knowledge` for prediction/evaluation.py and figures.py.

Those two modules leave prediction/ when the prediction-accuracy study moves onto the
simulator (issue 10, "One simulator"); until then they import ``Knowledge`` from here. The
import contract lists exactly these two imports as temporary exceptions
(docs/architecture.md). Delete this module with them.
"""

from crsaet.belief.knowledge import Knowledge

__all__ = ["Knowledge"]
