"""What the designer's benchmarks share: percentiles, and the CPU time of processes from /proc."""

import os


def pct(xs, q):
    """The ``q`` quantile of ``xs`` (nearest rank)."""
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def processes() -> dict:
    """Every process now (Linux ``/proc``): ``{pid: (cpu_s, parent, name, cmdline)}``, ``cpu_s``
    its user and system time so far (s), ``name`` its ``comm`` (the designer's side processes name
    themselves ``strongarm-...``)."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            name = open(f"/proc/{d}/comm").read().strip()
            cmd = open(f"/proc/{d}/cmdline").read().replace("\0", " ")
        except OSError:  # it ended meanwhile
            continue
        out[int(d)] = ((int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK"), int(fields[1]), name, cmd)
    return out


def tree(procs: dict, root: int) -> set:
    """``root`` and all its descendants among ``procs`` (:func:`processes`)."""
    kids: dict = {}
    for pid, (_, parent, _, _) in procs.items():
        kids.setdefault(parent, []).append(pid)
    out, todo = set(), [root]
    while todo:
        p = todo.pop()
        out.add(p)
        todo += kids.get(p, [])
    return out


def server_group(pid: int, root: int, name: str) -> str:
    """The group of a process of the server's tree: ``main``, what it names itself, or ``other``."""
    return "main" if pid == root else name.removeprefix("strongarm-") if name.startswith("strongarm-") else "other"
