"""Writes fig5_golden.json: two-delay maps of the gadi2013 example at three K_A, from the code it runs
against (for tests/test_delays_fast.py, which compares the fast map code with these numbers).

    PYTHONPATH=<tree>/src python tests/data/fig5_golden.py OUT.json

The stored file was written by the code before issue 11 (commit 9b95bb6: dense path counts, one
column at a time, one bisection halving per pass, one piece at a time, complex Horner).
"""

import json
import sys


from strongarm.analysis.delays import two_delay_map
from strongarm.config import build_system, load_example

KAS = (50.0, 125.0, 200.0)
BOX = (1.0, 0.5)
POINTS, COLUMNS = 40, 120


def main(out):
    cfg = load_example("gadi2013")
    maps = []
    for ka in KAS:
        P = build_system(cfg.with_value("controller.KA", ka)).force_characteristic
        m = two_delay_map(P, ("d1", "d2"), BOX[0], BOX[1], POINTS, columns=COLUMNS)
        maps.append({
            "KA": ka,
            "curves": [{"k": list(c.k), "closed": c.closed, "unstable_side": c.unstable_side,
                        "points": c.points.tolist(), "normals": c.normals.tolist()} for c in m.curves],
            "crossing_set_rad_s": [list(iv) for iv in m.crossing_set_rad_s],
            "counts": [c.tolist() for c in m.region.counts],
            "edges": [e.tolist() for e in m.region.d2_edges],
            "consistent": m.region.consistent,
        })
    with open(out, "w") as f:
        json.dump({"box": BOX, "points": POINTS, "columns": COLUMNS, "maps": maps}, f)


if __name__ == "__main__":
    main(sys.argv[1])
