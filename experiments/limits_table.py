"""The closed-form protocols of the paper evaluated exactly over lambda.

Writes ``OUT/limits_table.csv``: for the travelling wave (lambda -> 0 optimum; docs/paper-notes.md,
note 1) and the amplitude-1 standing wave (lambda -> infinity optimum; note 2), the exact spectral
P2, C2_mech, C2_chem and amplitude at lambda = 0 and on a log grid, beside the two closed-form
limits.  Run: ``python experiments/limits_table.py``.
"""

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.provenance import output_dir, stamp

OUT = output_dir()


def main():
    lams = np.concatenate([[0.0], 10.0 ** np.arange(-3, 13, 1.0)])
    rows = []
    for name, ctrl in (("travelling_wave", gs.limits.travelling_wave()),
                       ("standing_wave", gs.limits.standing_wave())):
        for lam in lams:
            ev = gs.evaluate(ctrl, lam)
            rows.append(dict(protocol=name, lam=lam, P2=ev.P2, C2=ev.C2, C2_mech=ev.C2_mech,
                             C2_chem=ev.C2_chem, amplitude=ev.amplitude,
                             P2_slow_turnover=gs.limits.P2_slow_turnover,
                             P2_fast_turnover=gs.limits.P2_fast_turnover))
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    path = stamp(table, OUT / "limits_table.csv", script=__file__, params={"lams": lams.tolist()})
    with pd.option_context("display.width", 140, "display.max_rows", 100):
        print(table.drop(columns=["P2_slow_turnover", "P2_fast_turnover"]).to_string(index=False))
    print(f"P2_slow_turnover = {gs.limits.P2_slow_turnover:.10f}, "
          f"P2_fast_turnover = {gs.limits.P2_fast_turnover:.10f}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
