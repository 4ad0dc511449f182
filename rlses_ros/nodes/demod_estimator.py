"""``demod_estimator``: the classical demodulation gradient estimator as a node."""

from .estimator_node import EstimatorNode
from ..node_base import run_node

__all__ = ['DemodEstimatorNode', 'main']


class DemodEstimatorNode(EstimatorNode):
    """Classical perturbation-based estimator (eqs. MISO, grad1, grad2)."""

    kind = 'demod_estimator'


def main(args=None):
    """Entry point of ``demod_estimator``."""
    raise SystemExit(run_node(DemodEstimatorNode, args))
