"""The full-model solver's failures: each says where (y), when (t) and what to change."""


class FullModelError(RuntimeError):
    """Base class of the full-model solver's failures."""


class DensityError(FullModelError):
    """The density left the range the solver accepts (``rho_floor < rho/rho_tilde <
    rho_ceiling``); the attributes say where and when.

    Attributes
    ----------
    eps, lam : float
    t, y : float
        Time point (within the period) and node of the extreme value.
    rho : float
        The offending value of ``rho / rho_tilde``.
    """

    def __init__(self, message, eps, lam, t, y, rho):
        super().__init__(message)
        self.eps, self.lam, self.t, self.y, self.rho = eps, lam, t, y, rho


class DensityCollapseError(DensityError):
    """The control drives rho towards zero: ``rho/rho_tilde <= rho_floor`` somewhere."""


class DensityBlowUpError(DensityError):
    """The control drives rho without bound (at lam > 0 the reaction has no positive
    equilibrium where ``u >= 1``): ``rho/rho_tilde >= rho_ceiling`` somewhere."""


class SolverError(FullModelError):
    """Newton's method on the periodic equations (or the adjoint's linear solve) failed."""


class PeriodicStateError(FullModelError):
    """The resolution levels of the periodic state did not agree to the tolerance."""
