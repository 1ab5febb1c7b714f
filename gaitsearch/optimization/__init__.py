"""Optimisation of P2 at fixed cost and bounded amplitude: the QCQP with its certificate
(``qcqp``), the certified optimum in a basis (``certified``), the paper's local optimiser
(``local``) and scans of the optimum over lambda (``scans``)."""
