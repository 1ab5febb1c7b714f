"""The main job: run every experiment script in ``experiments/`` at its default settings.

Each script writes its tables to ``data/`` (with a ``.meta.json`` provenance record beside each
CSV) and its figures next to them.  Run: ``python experiments/run_all.py``.
"""
import runpy
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ORDER = ["limits_table.py"]


def main():
    scripts = ORDER + sorted(p.name for p in HERE.glob("*.py")
                             if p.name not in ORDER and p.name != Path(__file__).name)
    for name in scripts:
        start = time.perf_counter()
        print(f"== {name}", flush=True)
        runpy.run_path(str(HERE / name), run_name="__main__")
        print(f"== {name} done in {time.perf_counter() - start:.1f} s", flush=True)


if __name__ == "__main__":
    sys.exit(main())
