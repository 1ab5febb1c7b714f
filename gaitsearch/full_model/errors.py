"""The full-model solver's failures: each says where (y), when (t, step) and what to change."""


class FullModelError(RuntimeError):
    """Base class of the full-model solver's failures."""


class DensityError(FullModelError):
    """The density left the range the solver accepts (``rho_floor < rho/rho_tilde <
    rho_ceiling``); the attributes say where and when.

    Attributes
    ----------
    eps, lam : float
    t, y : float
        Time (within the period being integrated) and cell centre of the extreme value.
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
    """Newton's method failed on an implicit stage (time step too large for the nonlinearity)."""


class PeriodicStateError(FullModelError):
    """The period map did not reach the periodic state within ``max_periods`` periods."""
