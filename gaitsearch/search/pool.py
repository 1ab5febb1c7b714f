"""The pool of a search: the best feasible gaits seen, and the table of its distinct gaits."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd

from gaitsearch.controls.control import Control
from gaitsearch.controls.coupling import control_from_drive
from gaitsearch.controls.symmetry import DISTINCT_RTOL, canonical_phase, distinct_rows
from gaitsearch.search.distinct import distinct_optima
from gaitsearch.search.feasible import AMPLITUDE_TOL
from gaitsearch.search.tables import wave_measures


class _Pool:
    """The best feasible gaits seen, rescaled to the evaluating solver's cost sphere, with a
    label per row: rows of one label lie on one ascent path (:mod:`gaitsearch.search.distinct`);
    rows added without labels get new ones."""

    def __init__(self, n_keep, cost, amplitude):
        self.n_keep, self.cost, self.bound = n_keep, cost, amplitude
        self.X = None
        self.vals = None
        self.labels = None
        self.added_labels = np.empty(0, dtype=np.int64)
        self._next_label = 0

    @property
    def size(self):
        return 0 if self.X is None else len(self.X)

    @property
    def best_x(self):
        return self.X[0]

    def add(self, X, vals, labels=None):
        """Offer rows X with their values; returns the feasible ones, rescaled, and their
        values (their labels in ``added_labels``)."""
        if labels is None:
            labels = self._next_label + np.arange(len(X))
            self._next_label += len(X)
        labels = np.asarray(labels, dtype=np.int64)
        C2 = vals["C2_mech"] + vals["C2_chem"]
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.where(C2 > 0, self.cost / C2, np.nan)
        vals = {k: v * r for k, v in vals.items()}
        X = X * np.sqrt(r)[:, None]
        ok = np.isfinite(r) & (vals["amplitude"] <= self.bound * (1 + AMPLITUDE_TOL))
        X, labels = X[ok], labels[ok]
        vals = {k: v[ok] for k, v in vals.items()}
        self.added_labels = labels
        if self.X is None:
            allX, allv, alll = X, vals, labels
        else:
            allX = np.concatenate([self.X, X])
            allv = {k: np.concatenate([self.vals[k], vals[k]]) for k in vals}
            alll = np.concatenate([self.labels, labels])
        if len(allX):
            order = np.argsort(allv["P2"], kind="stable")[::-1][: self.n_keep]
            self.X, self.vals = allX[order], {k: v[order] for k, v in allv.items()}
            self.labels = alll[order]
        return X, vals

    def table(self, basis, lam, strategy, path, n_keep, rtol=DISTINCT_RTOL, forms=None,
              coupling=None, control_basis=None):
        """``(table, n_distinct)``: the best ``n_keep`` distinct gaits of the pool, one row
        each, and the number of distinct gaits in the pool.  With ``forms`` the candidates are
        polished first (:func:`gaitsearch.search.distinct.distinct_optima`; the forms products
        spent are ``self.n_polish_products``); without, distinct up to the symmetries within
        ``rtol`` (:func:`gaitsearch.controls.symmetry.distinct_rows`).  With a ``coupling`` the
        pool holds drives in ``basis`` (the drive basis of ``control_basis``): rows show their
        (s1, u1) controls in ``control_basis``, with the drive, phi and tau."""
        rows = []
        self.n_polish_products = 0
        if self.X is None:
            return pd.DataFrame(rows), 0
        if forms is not None:
            distinct, products = distinct_optima(forms, self.cost, self.bound, self.X,
                                                 self.labels, rtol, lam)
        else:
            distinct, products = distinct_rows(basis, self.X, rtol, lam), 0
        self.n_polish_products = products
        for i in distinct[:n_keep]:
            ctrl = canonical_phase(Control(basis, self.X[i]))
            extra, shown = {}, basis.describe()
            if coupling is not None:
                extra = dict(phi=coupling.phi, tau=coupling.tau,
                             drive=json.dumps(ctrl.coeffs.tolist()))
                ctrl = control_from_drive(ctrl, coupling)
                shown = f"{control_basis.describe()} {coupling.describe()}"
            v = {k: float(self.vals[k][i]) for k in self.vals}
            rows.append(dict(
                lam=lam, basis=shown, extension=basis.extension, strategy=strategy,
                path=path, P2=v["P2"], C2=v["C2_mech"] + v["C2_chem"], C2_mech=v["C2_mech"],
                C2_chem=v["C2_chem"], amplitude=v["amplitude"], **wave_measures(ctrl),
                coeffs=json.dumps(ctrl.coeffs.tolist()), **extra))
        return pd.DataFrame(rows), len(distinct)
