"""Build docs/paper_equations.csv and docs/paper_equations.md from the paper's LaTeX source.

Maps every equation label of the source of arXiv:2405.09302 to its printed equation number and
section number.  Numbering rule (revtex, amsmath): equations are numbered in order through the
document; an ``equation`` environment gets one number unless it holds ``\\nonumber``; an ``align``
environment gets one number per line (lines split at ``\\\\``) without ``\\nonumber`` (so a
multi-line align whose other lines carry ``\\nonumber`` is one number); starred environments and
``$$...$$`` get none.  A label names the number of its own line, or, on an unnumbered line, the
environment's first numbered line.  Sections are numbered I, II, ... in order.

Run: ``python docs/make_paper_equations.py PATH/TO/SOURCE.tex`` (writes both files beside this
script).
"""
from __future__ import annotations

import csv
import re
import sys
from pathlib import Path

ENV = re.compile(r"\\begin\{(equation|align)(\*?)\}(.*?)\\end\{\1\*?\}", re.S)
SECTION = re.compile(r"\\section\{")
LABEL = re.compile(r"\\label\{([^}]*)\}")


def roman(n: int) -> str:
    out = ""
    for value, digits in ((10, "X"), (9, "IX"), (5, "V"), (4, "IV"), (1, "I")):
        while n >= value:
            out, n = out + digits, n - value
    return out


def cited(label: str) -> str:
    """The label as the code's docstrings cite it (``e:perf1`` -> ``perf1``)."""
    return label[2:] if label.startswith("e:") else label


def equations(text: str):
    """Rows (label, number, section, line of the source) for every labelled equation."""
    text = re.sub(r"(?<!\\)%.*", "", text)                       # drop comments
    body = text[text.index("\\begin{document}"):]
    offset = text.index("\\begin{document}")
    sections = [m.start() for m in SECTION.finditer(body)]
    rows, number = [], 0
    for m in ENV.finditer(body):
        kind, star, content = m.group(1), m.group(2), m.group(3)
        section = roman(sum(1 for s in sections if s < m.start()))
        lines = content.split("\\\\") if kind == "align" else [content]
        numbers = []
        for line in lines:
            if star or "\\nonumber" in line or "\\notag" in line:
                numbers.append(None)
            else:
                number += 1
                numbers.append(number)
        first = next((n for n in numbers if n is not None), None)
        for line, n in zip(lines, numbers):
            for label in LABEL.findall(line):
                where = text.count("\n", 0, offset + m.start()) + 1
                rows.append((label, n if n is not None else first, section, where))
    return rows


def main(source: str) -> None:
    here = Path(__file__).resolve().parent
    rows = equations(Path(source).read_text())
    with open(here / "paper_equations.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["label", "number", "section", "cited_as"])
        for label, n, section, _ in rows:
            w.writerow([label, "" if n is None else n, section, cited(label)])
    md = ["# The paper's equations by number", "",
          "Recho & Truskinovsky, *Optimal crawling: from mechanical to chemical actuation*, "
          "arXiv:2405.09302.  Each LaTeX label of the source (as the code's docstrings cite it, "
          "e.g. `perf1`, without the `e:` prefix) with its printed equation number and section. "
          "An empty number is an unnumbered (starred) equation.  Machine-readable: "
          "`docs/paper_equations.csv`; rebuilt by `docs/make_paper_equations.py`.", "",
          "| cited in the code as | LaTeX label | eq. | section |", "|---|---|---|---|"]
    md += [f"| `{cited(label)}` | `{label}` | {'' if n is None else f'({n})'} | {section} |"
           for label, n, section, _ in rows]
    (here / "paper_equations.md").write_text("\n".join(md) + "\n")
    print(f"{len(rows)} labels, {max(r[1] or 0 for r in rows)} numbered equations up to the "
          "last label")


if __name__ == "__main__":
    main(sys.argv[1])
