"""Write the shipped ALFA excerpt (tests/data/alfa-excerpt) from the full data.

Only the topics and columns uav_fdi.alfa.reader reads, gzip-compressed, for
four flights.  Values are copied unmodified.

    python benchmarks/make_alfa_excerpt.py [/work/shared/data/alfa]
"""

import csv
import gzip
import shutil
import sys
from pathlib import Path

from uav_fdi.alfa.reader import FAILURE_TOPICS, OUTPUT_TOPICS, TOPICS

FLIGHTS = [
    "carbonZ_2018-09-11-15-06-34_1_rudder_right_failure",
    "carbonZ_2018-09-11-17-27-13_2_both_ailerons_failure",
    "carbonZ_2018-09-11-14-16-55_no_failure",
    "carbonZ_2018-07-18-16-22-01_engine_failure_with_emr_traj",
]
OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "alfa-excerpt"


def main(src):
    src = Path(src)
    topics = {**TOPICS, **OUTPUT_TOPICS, **{f"failure_status-{f}": ["field.data"] for f in FAILURE_TOPICS}}
    for name in FLIGHTS:
        dst = OUT / name
        if dst.exists():
            shutil.rmtree(dst)
        dst.mkdir(parents=True)
        # the topics not read keep their %time column only: the record start is the earliest %time
        others = {p.name[len(name) + 1:-4]: [] for p in (src / name).glob(f"{name}-*.csv")}
        for topic, cols in {**others, **topics}.items():
            f = src / name / f"{name}-{topic}.csv"
            if not f.exists():
                continue
            with f.open(newline="") as fh:
                rows = list(csv.reader(fh))
            idx = [rows[0].index(c) for c in ["%time", *cols]]
            with gzip.open(dst / (f.name + ".gz"), "wt", newline="", compresslevel=9) as out:
                w = csv.writer(out, lineterminator="\n")
                for r in rows:
                    if r:
                        w.writerow([r[i] for i in idx])
    total = sum(p.stat().st_size for p in OUT.rglob("*.gz"))
    print(f"wrote {OUT}: {total / 1e6:.2f} MB")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data/alfa")
