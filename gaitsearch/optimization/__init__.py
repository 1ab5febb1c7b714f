"""Optimisation of P2 at fixed cost and bounded amplitude: the certified QCQP solve and the
paper's local optimiser."""
