"""``rls_estimator``: the paper's RLS gradient estimator as a node."""

from .estimator_node import EstimatorNode
from ..node_base import run_node

__all__ = ['RLSEstimatorNode', 'main']


class RLSEstimatorNode(EstimatorNode):
    """RLS estimator (eqs. siso_static_rls1-3, siso_static_rls11-31)."""

    kind = 'rls_estimator'


def main(args=None):
    """Entry point of ``rls_estimator``."""
    raise SystemExit(run_node(RLSEstimatorNode, args))
