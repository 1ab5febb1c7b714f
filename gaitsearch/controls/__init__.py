"""Controls: bases of space-time modes (``basis``), controls in them (``control``), the
problem's symmetries (``symmetry``: time shift, reflection, canonical phase) and measures of
their wave shape (``waves``: theta, travelling fractions)."""

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
