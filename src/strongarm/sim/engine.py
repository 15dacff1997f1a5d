"""Time-domain engine: fixed-step RK4 with delay history, or adaptive (solve_ivp).

Integration (``method = "rk4"``): classical fourth-order Runge-Kutta with
step ``dt``.  Within a step the controller command is held (a digital
controller updates at multiples of ``Ts``, which must be a multiple of
``dt``); external inputs are evaluated at the stage times; delayed signals
are read from the stored history by cubic Lagrange interpolation on four
stored points around ``t - tau`` (fourth-order accurate), which requires every
positive delay to be at least ``dt``: the delayed values of a step's first
stage come from earlier steps only, those of its later stages (``t + dt/2``,
``t + dt``) are read once the step's own signal is stored, so a delay between
``dt`` and ``3 dt`` interpolates and never reads a slot not yet written.  Stated accuracy: halving ``dt`` changes every
recorded signal by less than ``(dt |lambda|max)^4 / 50`` of its peak, where
``|lambda|max`` is the largest eigenvalue magnitude of the delay-free part
(RK4 is fourth order; the constant is tested on the example configs, whose
worst case is 1/80).  When that figure exceeds ``1e-6`` the run's notes say so.
A stiff model (``dt |lambda|max > 0.5``) is integrated with ``n`` internal steps
per output step so that ``dt/n |lambda|max <= 0.5`` (RK4 diverges beyond 2.78),
and the notes say so.

Batches: the state carries a leading dimension ``N``; all samples share one
time grid.  Matrices may be shared (2-D) or per sample (3-D, shape ``(N, a, b)``).

``method = "adaptive"``: scipy ``solve_ivp`` (DOP853, rtol 1e-9, atol
1e-12 of the state scale) for delay-free models, restarted at every sample
instant of a digital controller; one sample only.
"""

from __future__ import annotations

import collections
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ModelError, NotSupportedError
from .digital import DiscreteController
from .equilibrium import equilibrium
from .inputs import Signal
from .model import SimModel

__all__ = ["SimResult", "simulate", "Batch"]


def _mv(M, v):
    """``M @ v`` for a batch ``v`` of shape (N, b): M is (a, b) shared or (N, a, b)."""
    if M.ndim == 2:
        return v @ M.T
    return np.einsum("nab,nb->na", M, v)


@dataclass
class Batch:
    """Per-sample plant matrices for a batch of parameter sets (leading dimension N)."""

    N: int
    Lx: np.ndarray
    Ld: np.ndarray
    Lr: np.ndarray
    Ax: np.ndarray
    Bd: np.ndarray
    Br: np.ndarray
    delays: np.ndarray  # (N, nD) seconds


@dataclass
class SimResult:
    """Trajectories of one run (or a batch).

    Attributes
    ----------
    t : numpy.ndarray
        Time grid (s).
    signals : dict of str -> numpy.ndarray
        Each recorded signal, shape ``(T,)`` or ``(T, N)`` for a batch.
    inputs : dict of str -> numpy.ndarray
        The driving signals on the grid.
    settle_time : float
        Time after which every input is constant.
    dt : float
    method : str
    notes : list of str
    """

    t: np.ndarray
    signals: dict
    inputs: dict
    settle_time: float
    dt: float
    method: str
    notes: list = field(default_factory=list)
    input_period: float | None = None


class _Plant:
    """Vectorised evaluation of a :class:`SimModel` (see module docstring)."""

    def __init__(self, model: SimModel, human: Signal, load: Signal | None, batch: Batch | None):
        P = model.plant
        self.m = model
        self.human = human
        self.load = load
        self.N = batch.N if batch is not None else 1
        mats = batch if batch is not None else P
        self.Lx, self.Ld, self.Lr = mats.Lx, mats.Ld, mats.Lr
        self.Ax, self.Bd, self.Br = mats.Ax, mats.Bd, mats.Br
        self.n = P.n
        self.in_kind = []
        for c in P.inputs:
            if c.src == model.human_input:
                if c.k > human.max_derivative() and human.kind not in ("ramp", "csv"):
                    raise InputError(
                        f"the model needs derivative {c.k} of its input {c.src} (the velocity reflex acts on "
                        f"the derivative of theta_vd) but a {human.kind} input has none; use a smooth "
                        "input or give the step a rise time", "input",
                    )
                self.in_kind.append(("human", c.k))
            elif c.src == "f_ext":
                self.in_kind.append(("load", c.k))
            elif c.src == "f_nl":
                if c.k:
                    raise NotSupportedError("a derivative of the nonlinear load is needed: not supported", "simulation")
                self.in_kind.append(("nl", 0))
            elif c.src == model.command:
                if c.k:
                    raise NotSupportedError("the plant needs the derivative of the sampled command", "simulation")
                self.in_kind.append(("u", 0))
            else:
                raise ModelError(f"internal: unexpected input {c.src}", "simulation")
        self.i_nl = [i for i, k in enumerate(self.in_kind) if k[0] == "nl"]
        self.i_u = [i for i, k in enumerate(self.in_kind) if k[0] == "u"]
        self.i_known = [i for i, k in enumerate(self.in_kind) if k[0] in ("human", "load")]
        self.iy = P.index("y_e")
        self.iv = P.index("v_e")
        self.cidx = [P.index(c.src, c.k) for c in P.delayed]
        # recorded signals: plant signals, or the command when it is an input of the plant
        self.rec_cmd = [j for j, r in enumerate(model.record) if r == model.command and model.controller is not None]
        self.rec = [P.index(r) if j not in self.rec_cmd else 0 for j, r in enumerate(model.record)]
        self.meas_idx = [P.index(s) for s in model.meas]
        self.nl = model.nonlinear
        # sub-matrices
        def cols(M, idx):
            return M[..., idx] if idx else None
        self.Lr_k, self.Lr_nl, self.Lr_u = cols(self.Lr, self.i_known), cols(self.Lr, self.i_nl), cols(self.Lr, self.i_u)
        self.Br_k, self.Br_nl, self.Br_u = cols(self.Br, self.i_known), cols(self.Br, self.i_nl), cols(self.Br, self.i_u)
        C = model.controller
        self.cont_ctrl = C is not None and model.digital is None
        if C is not None:
            oi = C.index(model.command)
            order = [C.input_index(s) for s in model.meas]
            self.cA, self.cB = C.Ax, C.Br[:, order]
            self.cC, self.cD = C.Lx[oi : oi + 1], C.Lr[oi : oi + 1][:, order]
            self.nc = C.n if self.cont_ctrl else 0
        else:
            self.nc = 0
        # a continuous controller whose measured signals move with the command at the same instant
        # (Lr_u of the measured rows: the arm's inertia on the extender's acceleration) closes an
        # algebraic loop through the limiter, u = limit(cC xc + cD (m + Dm u)); it is solved as
        # u = limit((cC xc + cD m) / (1 - b)), b = cD Dm, unique for b < 1 (the limiter is monotone
        # with slope 0 or 1), and refused otherwise
        self.fb_Dm = self.fb_b = None
        if self.cont_ctrl and self.Lr_u is not None:
            Dm = self.Lr_u[..., self.meas_idx, 0]
            if np.any(Dm != 0.0):
                b = Dm @ self.cD[0]
                if np.any(b >= 1.0 - 1e-9):
                    raise ModelError(
                        f"the measured {', '.join(model.meas)} respond(s) instantly to the command {model.command} "
                        f"with loop gain {float(np.max(b)):.4g} >= 1 (the controller's feed-through times that "
                        "response): with command limits the algebraic loop has no unique solution; lower the "
                        "controller's high-frequency gain (its feed-through) or sample it (--Ts)", "simulation")
                self.fb_Dm = Dm
                self.fb_b = b[..., None] if np.ndim(b) else b

    def known_inputs(self, t: float) -> np.ndarray:
        vals = []
        for kind, k in (self.in_kind[i] for i in self.i_known):
            if kind == "human":
                vals.append(float(self.human(np.array([t]), k)[0]))
            else:
                v = float(self.load(np.array([t]), k)[0]) if self.load is not None else 0.0
                vals.append(v + (self.m.load if k == 0 else 0.0))
        return np.asarray(vals)

    def f_nl(self, y, v):
        nl = self.nl
        if nl is None:
            return np.zeros_like(y)
        if nl["kind"] == "gravity":
            return -nl["mgl"] * np.cos(y)
        pen = y - nl["y_c"]
        push = nl["K"] * pen + nl["C"] * v
        return np.where(pen > 0, -np.maximum(push, 0.0), 0.0)

    def limit(self, u, u_prev, dt):
        L = self.m.limits
        if not L.active:
            return u
        u = np.clip(u, L.lo, L.hi)
        if math.isfinite(L.rate) and u_prev is not None:
            step = L.rate * dt
            u = np.clip(u, u_prev - step, u_prev + step)
        return u

    def evaluate(self, x, xc, Sd, Rk, u_held, u_prev=None, dt=0.0):
        """Signals and derivatives at one time: returns (S, xdot, xcdot, u).

        Each signal is ``(Lx x) + (Ld Sd) + (LrK Rk)``, each product summed on its
        own first, as the C kernel does."""
        S = _mv(self.Lx, x)
        if Sd is not None and Sd.shape[1]:
            S = S + _mv(self.Ld, Sd)
        if Rk is not None and self.Lr_k is not None:
            S = S + _mv(self.Lr_k, Rk)
        fnl = None
        if self.Lr_nl is not None:
            fnl = self.f_nl(S[:, self.iy], S[:, self.iv])[:, None]
            S = S + _mv(self.Lr_nl, fnl)
        u = u_held
        xcd = None
        if self.cont_ctrl:
            meas = S[:, self.meas_idx]
            ucmd = _mv(self.cC, xc) + _mv(self.cD, meas)
            if self.fb_Dm is not None:
                ucmd = ucmd / (1.0 - self.fb_b)
            u = self.limit(ucmd, u_prev, dt)
            if self.fb_Dm is not None:
                meas = meas + self.fb_Dm * u
            xcd = _mv(self.cA, xc) + _mv(self.cB, meas)
        if self.Lr_u is not None and u is not None:
            S = S + _mv(self.Lr_u, u)
        xd = _mv(self.Ax, x)
        if Sd is not None and Sd.shape[1]:
            xd = xd + _mv(self.Bd, Sd)
        if Rk is not None and self.Br_k is not None:
            xd = xd + _mv(self.Br_k, Rk)
        if fnl is not None:
            xd = xd + _mv(self.Br_nl, fnl)
        if self.Br_u is not None and u is not None:
            xd = xd + _mv(self.Br_u, u)
        return S, xd, xcd, u


def _equilibrium(pl: _Plant, Rk0: np.ndarray, digital):
    """Static balance for the inputs at t = 0 (:func:`strongarm.sim.equilibrium.equilibrium`),
    on the branch nearest the operating point (a lifted mass's ``y0``, else 0)."""
    nl = pl.nl
    target = float(nl.get("y0", 0.0)) if nl is not None else 0.0
    return equilibrium(pl, Rk0, digital, target)


#: Largest number of RK4 steps in one run, a stiff model's sub-steps included.  A run holds about
#: 170 bytes a step (its half-step input grid, the tables of the loop, the recorded signals; peak
#: RSS of `strongarm simulate gadi2013 --duration 1000`, 1e6 steps: 265 MB against 95 MB for 1e4):
#: 2e7 steps are about 3.4 GB (1e8 ran out of 8 GB).
MAX_STEPS = 20_000_000
#: Largest number of recorded samples per signal over all the runs of a batch.
MAX_RECORDED = 20_000_000


def check_sample_time(Ts: float, duration: float) -> None:
    """Refuse a controller sample time ``Ts`` (s) longer than the run: it would never update (and
    a ratio ``Ts/dt`` past int32 made the C kernel divide by zero)."""
    if Ts > duration * (1 + 1e-12):
        raise InputError(f"the controller's sample time Ts = {Ts:g} s is longer than the run ({duration:g} s): it "
                         "would never update", "--Ts")


def simulate(
    model: SimModel,
    human: Signal,
    load: Signal | None = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    method: str = "rk4",
    initial: str = "equilibrium",
    batch: Batch | None = None,
    record_every: int = 1,
    engine: str = "auto",
    threads: int | None = None,
    max_steps: int = MAX_STEPS,
) -> SimResult:
    """Run the model (see the module docstring).

    Parameters
    ----------
    model : SimModel
    human : Signal
        The person's input (``u_h``, ``theta_vd``) or the recorded ``f_eh`` (replay).
    load : Signal, optional
        External force on the environment side, added to the model's constant load.
    duration, dt : float
        Seconds.
    method : str
        ``"rk4"`` or ``"adaptive"``.
    initial : str
        ``"equilibrium"`` (static balance with the inputs at t = 0, the one with ``y_e`` nearest the
        operating point, residual checked: :mod:`strongarm.sim.equilibrium`; a
        :class:`~strongarm.errors.ModelError` on ``simulation.initial`` when there is none) or
        ``"rest"`` (zero state).
    batch : Batch, optional
        Per-sample matrices for N parameter sets.
    record_every : int
        Keep every k-th step in the output.
    engine : str
        ``"auto"`` (the C kernel when built, else numpy), ``"native"``, ``"native-single"`` (a batch
        through the one-sample-at-a-time C kernel, the reference of the lane kernel) or ``"python"``.
        A ``model.digital`` that overrides :meth:`DiscreteController.step` (a controller
        in the loop, e.g. the C runtime through :mod:`strongarm.cosim`) always runs in the
        numpy loop, which calls ``step(x, m)`` exactly once per sample, in order.
    max_steps : int
        The most RK4 steps the run may take, the internal sub-steps of a stiff model included
        (:data:`MAX_STEPS`; the designer passes fewer).  More is refused before anything is
        allocated: an :class:`~strongarm.errors.InputError` on ``--duration`` when the output grid
        alone has more, a :class:`~strongarm.errors.ModelError` on ``model`` when the stiffness does
        (a parameter far out of its physical range; :func:`strongarm.sim.run.simulate_config`
        names it).
    threads : int, optional
        Threads for the C kernel on a batch (default: one per core).
    """
    if not (duration > 0 and math.isfinite(duration)):
        raise InputError(f"must be > 0, got {duration}", "--duration")
    if not (dt > 0 and math.isfinite(dt)):
        raise InputError(f"must be > 0, got {dt}", "--dt")
    if dt > duration:
        raise InputError(f"dt = {dt:g} s is longer than the run ({duration:g} s)", "--dt")
    if method not in ("rk4", "adaptive"):
        raise InputError(f"unknown method {method!r} (rk4 or adaptive)", "method")
    if initial not in ("equilibrium", "rest"):
        raise InputError(f"unknown initial state {initial!r} (equilibrium or rest)", "initial")
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise InputError(f"must be a positive integer, got {record_every!r}", "record_every")
    P = model.plant
    taus = batch.delays if batch is not None else model.plant.delay_seconds(model.delays)[None, :]
    pos = taus[taus > 0]
    if pos.size and dt > float(np.min(pos)) * (1 + 1e-12):
        raise InputError(
            f"dt = {dt:g} s is larger than the smallest positive delay {float(np.min(pos)):g} s", "--dt"
        )
    dig = model.digital
    ratio = 1
    if dig is not None:
        ratio = dig.Ts / dt
        if dt > dig.Ts * (1 + 1e-12):
            raise InputError(f"dt = {dt:g} s is larger than the controller's sample time Ts = {dig.Ts:g} s", "--dt")
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise InputError(f"Ts = {dig.Ts:g} s must be a whole multiple of dt = {dt:g} s", "--dt")
        ratio = int(round(ratio))
        check_sample_time(dig.Ts, duration)
    if duration / dt > max_steps:
        raise InputError(
            f"{duration / dt:.3g} steps of {dt:g} s: more than the {max_steps:.3g} one run may take (its time "
            f"grid alone would need {8 * duration / dt / 2**30:.3g} GiB); shorten the run or raise dt", "--duration")
    if method == "adaptive":
        if batch is not None or P.delayed:
            raise NotSupportedError("the adaptive integrator is for one delay-free run; use rk4", "method")
        return _simulate_adaptive(model, human, load, duration, dt, initial)
    pl = _Plant(model, human, load, batch)
    N = pl.N
    steps = int(round(duration / dt))
    points = (steps // max(1, int(record_every)) + 1) * N
    if points > MAX_RECORDED:
        raise InputError(
            f"the run would record {points:.3g} samples per signal ({N} run(s)), more than {MAX_RECORDED:.0e}; "
            "shorten the run, raise dt or record every k-th step", "--duration")
    t_grid = np.arange(steps + 1) * dt
    # stiff models: RK4 needs dt |lambda| well inside its stability region (2.78); sub-step
    # internally so that dt_int |lambda|max <= 0.5, and record on the requested grid
    lam = _fastest_mode(pl)
    if not math.isfinite(lam):
        raise ModelError("the model's state matrix is not finite (a parameter overflows its arithmetic)", "model")
    need = max(1.0, lam * dt / 0.5)  # RK4 sub-steps per output step (a float: it may be huge)
    if steps * need > max_steps:
        raise ModelError(
            f"stiff model: its fastest mode, {lam:.4g} rad/s, needs {math.ceil(need):.3g} RK4 steps per step of "
            f"{dt:g} s, {steps * math.ceil(need):.3g} in all, more than the {max_steps:.3g} one run may take (such a "
            "mode comes from a parameter far outside its physical range)", "model")
    n_sub = math.ceil(need)
    dt_user = dt
    if n_sub > 1:
        dt = dt / n_sub
        steps *= n_sub
        ratio *= n_sub
        record_every *= n_sub
    Rk0 = pl.known_inputs(0.0)
    if initial == "equilibrium":
        eq = _equilibrium(pl, Rk0, dig)
        x, xc, xdig, Sd0, u_eq = eq.x, eq.xc, eq.xd, eq.Sd, eq.u
        eq_notes = eq.notes
    else:  # rest
        eq_notes = []
        x = np.zeros((N, pl.n))
        xc = np.zeros((N, pl.nc))
        xdig = np.zeros((N, dig.Ad.shape[0] if dig is not None else 0))
        Sd0 = np.zeros((N, len(pl.cidx)))
        u_eq = np.zeros((N, 1)) if pl.i_u else None
    prob = _prepare(pl, model, human, load, taus, steps, dt, ratio, record_every, x, xc, xdig, Sd0, u_eq)
    notes = list(model.notes) + eq_notes
    if n_sub > 1:
        notes.append(
            f"stiff model (fastest mode {lam:.4g} rad/s): RK4 ran {n_sub} internal steps of {dt:.3g} s per "
            f"output step of {dt_user:.3g} s"
        )
    if accuracy_bound(lam, dt) > 1e-6:
        notes.append(
            f"dt x fastest mode = {lam * dt:.3g} (fastest mode {lam:.4g} rad/s): expected accuracy about "
            f"{accuracy_bound(lam, dt):.1g} of the peaks; reduce dt for more"
        )
    # a digital controller with its own step() (e.g. the C runtime in the loop, strongarm.cosim)
    # runs in the numpy loop, which calls step(x, m) exactly once per sample, in order
    custom = dig is not None and type(dig).step is not DiscreteController.step
    if custom and engine in ("native", "native-single"):
        raise NotSupportedError("a controller with its own step() runs only with engine='python'", "engine")
    use_native = not custom and (engine in ("native", "native-single") or (engine == "auto" and _native_ok()))
    if use_native:
        from .native import run_native

        run_native(prob, N, dt, threads=threads, kernel="single" if engine == "native-single" else "auto")
        used = "rk4 (native kernel)"
    else:
        _loop_python(prob, pl, dt)
        used = "rk4"
    out = prob["out"]
    T_out = prob["T_out"]
    t_out = t_grid[:: record_every // n_sub][:T_out]
    sig = {}
    for j, name in enumerate(model.record):
        v = out[:, :, j]
        sig[name] = v[:, 0] if batch is None else v
    hs = human(t_out)
    ls = (load(t_out) if load is not None else np.zeros_like(t_out)) + model.load
    settle = max(human.settle_time, load.settle_time if load is not None else 0.0)
    return SimResult(t_out, sig, {model.human_input: hs, "f_ext": ls}, settle, dt_user, used, notes,
                     _period(human, load))


def accuracy_bound(lam: float, dt: float) -> float:
    """The stated RK4 accuracy ``(dt |lambda|max)^4 / 50`` (relative to the peaks)."""
    return (lam * dt) ** 4 / 50.0


def _fastest_mode(pl) -> float:
    """Largest |eigenvalue| of the delay-free part of the plant (rad/s), over every sample of a
    batch: the sub-steps it sets must keep the fastest sample inside RK4's stability region."""
    if not pl.Ax.size:
        return 0.0
    if not np.all(np.isfinite(pl.Ax)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(pl.Ax))))


def _native_ok() -> bool:
    from ..native import available

    return available()


#: The known inputs on a run's half-step grid, kept by signal, derivative order and grid (the last
#: :data:`_COLUMNS_MAX`): the designer simulates the same input on the same grid at every slider
#: event, and a smooth input over 10 s at 1 kHz costs 0.75 ms a column.  Only analytic signals (no
#: CSV data) are kept; each array is read-only.
_COLUMNS: collections.OrderedDict = collections.OrderedDict()
_COLUMNS_MAX = 16
_COLUMNS_LOCK = threading.Lock()


def _column(sig, th, k: int, steps: int, dt: float) -> np.ndarray:
    """``sig(th, k)`` on the grid ``th = arange(2 steps + 1) dt / 2``, from :data:`_COLUMNS` if there."""
    if type(sig) is not Signal or sig.data is not None:
        return sig(th, k)
    key = (sig.kind, repr(sorted(sig.params.items())), int(k), int(steps), float(dt))
    with _COLUMNS_LOCK:
        hit = _COLUMNS.get(key)
        if hit is not None:
            _COLUMNS.move_to_end(key)
            return hit
    v = np.array(sig(th, k), dtype=float)
    v.setflags(write=False)
    with _COLUMNS_LOCK:
        _COLUMNS[key] = v
        while len(_COLUMNS) > _COLUMNS_MAX:
            _COLUMNS.popitem(last=False)
    return v


def _prepare(pl, model, human, load, taus, steps, dt, ratio, record_every, x, xc, xdig, Sd0, u_eq) -> dict:
    """Every table the RK4 loop needs, for the Python loop and the C kernel alike."""
    N, n = pl.N, pl.n
    nD = len(pl.cidx)
    # known inputs at every half step
    th = np.arange(2 * steps + 1) * (0.5 * dt)
    cols = []
    for kind, k in (pl.in_kind[i] for i in pl.i_known):
        if kind == "human":
            cols.append(_column(pl.human, th, k, steps, dt))
        else:
            v = _column(pl.load, th, k, steps, dt) if pl.load is not None else np.zeros_like(th)
            cols.append(v + (model.load if k == 0 else 0.0))
    R = np.column_stack(cols) if cols else np.zeros((len(th), 0))
    # delay interpolation: cubic Lagrange on the four stored points around t - tau
    M = taus.shape[0] if nD else 1
    dstart = np.zeros((M, 3, nD), np.int32)
    dw = np.zeros((M, 3, nD, 4))
    Lbuf = 4
    if nD:
        # a delay longer than the run reads only the history before t = 0 (the first sample, as
        # every tap before it is clamped there): taken as a delay of the run's length, the same
        # values with a buffer and offsets the run's size (a delay of 1e9 s overflowed them)
        lag = np.minimum(taus / dt, steps + 8.0)
        Lbuf = int(math.ceil(float(np.max(lag)))) + 6
        for st, c in enumerate((0.0, 0.5, 1.0)):
            p = c - lag
            base = np.floor(p).astype(int)
            # stage 0 is read before this step's signal is computed: its taps end a step back;
            # stages 1 and 2 are read after it is stored, so their taps may end at this step
            start = np.minimum(base - 1, -4 if st == 0 else -3)
            frac = p - start
            w = np.ones(frac.shape + (4,))
            for j in range(4):
                for m in range(4):
                    if m != j:
                        w[..., j] *= (frac - m) / (j - m)
            dstart[:, st, :] = start
            dw[:, st, :, :] = w
    T_out = steps // record_every + 1
    nd = xdig.shape[1]
    dig = model.digital

    def mats(name):
        return getattr(pl, name)

    def stride(a, per):
        return int(np.prod(a.shape[1:])) if (a is not None and a.ndim == per) else 0

    plant = {}
    for name, src in (("Lx", pl.Lx), ("Ld", pl.Ld), ("LrK", pl.Lr_k), ("Lrnl", pl.Lr_nl), ("Lru", pl.Lr_u),
                      ("Ax", pl.Ax), ("Bd", pl.Bd), ("BrK", pl.Br_k), ("Brnl", pl.Br_nl), ("Bru", pl.Br_u)):
        if src is None:
            plant[name] = np.zeros((1,))
            plant["s_" + name] = 0
            continue
        a = np.ascontiguousarray(src, float)
        plant[name] = a
        plant["s_" + name] = int(np.prod(a.shape[1:])) if a.ndim == 3 else 0
    nl = model.nonlinear
    nl_kind = 0 if nl is None else (1 if nl["kind"] == "gravity" else 2)
    nlp = (nl["mgl"], 0.0, 0.0) if nl_kind == 1 else ((nl["K"], nl["C"], nl["y_c"]) if nl_kind == 2 else (0.0, 0.0, 0.0))
    L = model.limits
    prob = dict(
        N=N, n=n, nS=pl.Lx.shape[-2], nD=nD, nK=R.shape[1], nc=pl.nc, nm=len(pl.meas_idx), nd=nd,
        nrec=len(pl.rec), has_nl=int(pl.Lr_nl is not None), has_u=int(pl.Lr_u is not None),
        cont_ctrl=int(pl.cont_ctrl), digital=int(dig is not None), comp_delay=int(model.computation_delay),
        steps=steps, ratio=ratio, record_every=record_every, Lbuf=Lbuf,
        cA=pl.cA if pl.cont_ctrl else None, cB=pl.cB if pl.cont_ctrl else None,
        cC=pl.cC if pl.cont_ctrl else None, cD=pl.cD if pl.cont_ctrl else None,
        dA=dig.Ad if dig is not None else None, dB=dig.Bd if dig is not None else None,
        dC=dig.Cd if dig is not None else None, dD=dig.Dd if dig is not None else None,
        meas_idx=np.asarray(pl.meas_idx, np.int32), R=np.ascontiguousarray(R),
        s_delay=int(M > 1) if nD else 0, dstart=dstart, dw=dw, cidx=np.asarray(pl.cidx, np.int32),
        nl_kind=nl_kind, nl_p0=nlp[0], nl_p1=nlp[1], nl_p2=nlp[2], iy=pl.iy, iv=pl.iv,
        lo=L.lo, hi=L.hi, rate=L.rate, limits_active=int(L.active),
        rec_idx=np.asarray(pl.rec, np.int32), rec_cmd=np.asarray([1 if j in pl.rec_cmd else 0 for j in range(len(pl.rec))], np.int32),
        x0=np.ascontiguousarray(x), xc0=np.ascontiguousarray(xc), xd0=np.ascontiguousarray(xdig),
        Sd0=np.ascontiguousarray(Sd0), u0=np.ascontiguousarray(u_eq[:, 0] if u_eq is not None else np.zeros(N)),
        out=np.zeros((T_out, N, len(pl.rec))), T_out=T_out,
    )
    prob.update(plant)
    return prob


def _loop_python(prob: dict, pl: _Plant, dt: float) -> None:
    """The RK4 loop in numpy (the reference for the C kernel; same operation order)."""
    N, nD = prob["N"], prob["nD"]
    steps, ratio, rec_every, Lbuf = prob["steps"], prob["ratio"], prob["record_every"], prob["Lbuf"]
    R = prob["R"]
    x = prob["x0"].copy()
    xc = prob["xc0"].copy()
    xdig = prob["xd0"].copy()
    has_u = bool(prob["has_u"])
    u = prob["u0"][:, None].copy() if has_u else None
    u_prev = u.copy() if has_u else None
    pending = u.copy() if has_u else None
    dig = pl.m.digital
    hist = np.zeros((Lbuf, N, max(nD, 1)))
    if nD:
        hist[0] = prob["Sd0"]
    dstart, dw = prob["dstart"], prob["dw"]
    ar4 = np.arange(4)
    out = prob["out"]

    def delayed(step, st):
        if not nD:
            return None
        res = np.empty((N, nD))
        for j in range(nD):
            if dstart.shape[0] == 1:
                pos = np.clip(step + dstart[0, st, j] + ar4, 0, step) % Lbuf
                res[:, j] = dw[0, st, j] @ hist[pos, :, j]
            else:
                pos = np.clip(step + dstart[:, st, j][:, None] + ar4, 0, step) % Lbuf
                res[:, j] = np.sum(hist[pos, np.arange(N)[:, None], j] * dw[:, st, j], axis=1)
        return res

    k_out = 0
    nK = R.shape[1]
    for step in range(steps + 1):
        Rk0 = R[2 * step][None, :] if nK else None
        Sd1 = delayed(step, 0)
        if dig is not None and step % ratio == 0:
            S_now, _, _, _ = pl.evaluate(x, xc, Sd1, Rk0, u, u_prev, dt)
            meas = S_now[:, pl.meas_idx]
            ucmd, xdig = dig.step(xdig, meas)
            ucmd = pl.limit(ucmd, u_prev, dt * ratio)
            if pl.m.computation_delay:
                unew, pending = pending, ucmd
            else:
                unew = ucmd
            u_prev = unew
            u = unew
        S1, k1, kc1, ucur = pl.evaluate(x, xc, Sd1, Rk0, u, u_prev, dt)
        if pl.cont_ctrl:
            u_prev = ucur
        if nD:
            hist[step % Lbuf] = S1[:, pl.cidx]
        Sd2, Sd3 = delayed(step, 1), delayed(step, 2)  # their taps may include this step's signal
        if step % rec_every == 0 and k_out < prob["T_out"]:
            out[k_out] = S1[:, pl.rec]
            for j in pl.rec_cmd:
                out[k_out, :, j] = ucur[:, 0]
            k_out += 1
        if step == steps:
            break
        if not np.all(np.isfinite(x)):
            out[k_out:] = np.nan
            break
        Rh = R[2 * step + 1][None, :] if nK else None
        Re = R[2 * step + 2][None, :] if nK else None
        h2 = 0.5 * dt
        nc = pl.nc
        _, k2, kc2, _ = pl.evaluate(x + h2 * k1, xc + h2 * kc1 if nc else xc, Sd2, Rh, u, u_prev, dt)
        _, k3, kc3, _ = pl.evaluate(x + h2 * k2, xc + h2 * kc2 if nc else xc, Sd2, Rh, u, u_prev, dt)
        _, k4, kc4, _ = pl.evaluate(x + dt * k3, xc + dt * kc3 if nc else xc, Sd3, Re, u, u_prev, dt)
        x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        if nc:
            xc = xc + (dt / 6.0) * (kc1 + 2 * kc2 + 2 * kc3 + kc4)


#: The adaptive integrator's bounds: output points, and evaluations of the model (about 30 us each
#: in Python: a minute).  An explicit method on a stiff model would need far more: refused, naming rk4.
MAX_ADAPTIVE_POINTS = 1_000_000
MAX_ADAPTIVE_EVALUATIONS = 1_000_000


class _Budget(Exception):
    pass


def _simulate_adaptive(model, human, load, duration, dt, initial) -> SimResult:
    """One delay-free run by scipy's DOP853 (rtol 1e-9), restarted at every controller sample;
    at most :data:`MAX_ADAPTIVE_POINTS` output points and :data:`MAX_ADAPTIVE_EVALUATIONS`
    evaluations of the model."""
    from scipy.integrate import solve_ivp

    if duration / dt > MAX_ADAPTIVE_POINTS:
        raise InputError(f"{duration / dt:.3g} output steps of {dt:g} s: more than the {MAX_ADAPTIVE_POINTS:.0e} the "
                         "adaptive integrator records (rk4 takes more); shorten the run or raise dt", "--duration")
    pl = _Plant(model, human, load, None)
    lam = _fastest_mode(pl)
    # an explicit method's steps are bounded by its stability region (|h lambda| <= about 6 for
    # DOP853, 12 evaluations a step): at least 2 lambda T evaluations, whatever the tolerance
    if 2.0 * lam * duration > MAX_ADAPTIVE_EVALUATIONS:
        raise ModelError(
            f"stiff model for the adaptive integrator: its fastest mode, {lam:.4g} rad/s, needs at least "
            f"{2.0 * lam * duration:.2g} evaluations of the model over {duration:g} s, more than its "
            f"{MAX_ADAPTIVE_EVALUATIONS:.0e}; use --method rk4, which sub-steps it", "--method")
    dig = model.digital
    Rk0 = pl.known_inputs(0.0)
    u = np.zeros((1, 1)) if pl.i_u else None
    if initial == "equilibrium":
        eq = _equilibrium(pl, Rk0, dig)
        x, xc, xdig, u_eq = eq.x, eq.xc, eq.xd, eq.u
        if u_eq is not None:
            u = u_eq.copy()
    else:
        x, xc = np.zeros((1, pl.n)), np.zeros((1, pl.nc))
        xdig = np.zeros((1, dig.Ad.shape[0] if dig is not None else 0))
    n, nc = pl.n, pl.nc
    t_grid = np.arange(int(round(duration / dt)) + 1) * dt
    z = np.concatenate([x[0], xc[0]])
    scale = max(1e-12, float(np.max(np.abs(z))) if z.size else 1.0)

    def rk(t):
        v = pl.known_inputs(t)
        return v[None, :] if v.size else None

    calls = [0]

    def f(t, zz, u_held):
        calls[0] += 1
        if calls[0] > MAX_ADAPTIVE_EVALUATIONS:
            raise _Budget
        _, xd, xcd, _ = pl.evaluate(zz[None, :n], zz[None, n:], None, rk(t), u_held)
        return np.concatenate([xd[0], xcd[0]]) if nc else xd[0]

    bounds = [0.0, duration]
    if dig is not None:
        bounds = list(np.arange(0.0, duration + 0.5 * dig.Ts, dig.Ts))
        if bounds[-1] < duration - 1e-12:
            bounds.append(duration)
        bounds[-1] = duration
    Z = np.empty((len(t_grid), n + nc))
    U = np.zeros(len(t_grid))
    pending = u.copy() if u is not None else None
    u_prev = u.copy() if u is not None else None
    for a, b in zip(bounds[:-1], bounds[1:]):
        if dig is not None:
            S_now, _, _, _ = pl.evaluate(z[None, :n], z[None, n:], None, rk(a), u)
            ucmd, xdig = dig.step(xdig, S_now[:, pl.meas_idx])
            ucmd = pl.limit(ucmd, u_prev, dig.Ts)
            if model.computation_delay:
                u, pending = pending, ucmd
            else:
                u = ucmd
            u_prev = u
        mask = (t_grid >= a - 1e-12) & (t_grid <= b + 1e-12)
        try:
            sol = solve_ivp(f, (a, b), z, method="DOP853", t_eval=t_grid[mask], rtol=1e-9,
                            atol=1e-12 * max(scale, 1.0), args=(u,))
        except _Budget:
            raise ModelError(
                f"the adaptive integrator evaluated the model {MAX_ADAPTIVE_EVALUATIONS:.0e} times by t = {a:.4g} s of "
                f"{duration:g} s (fastest mode {lam:.4g} rad/s: an explicit method on a stiff model); use --method rk4, "
                "which sub-steps it", "--method") from None
        if not sol.success:
            raise ModelError(f"the adaptive integrator failed: {sol.message}", "method")
        Z[mask] = sol.y.T
        if u is not None:
            U[mask] = u[0, 0]
        z = sol.y[:, -1]
    if dig is not None and abs(duration / dig.Ts - round(duration / dig.Ts)) < 1e-9:
        # the run ends on a sample instant: the command computed there is recorded (as by rk4)
        S_now, _, _, _ = pl.evaluate(z[None, :n], z[None, n:], None, rk(duration), u)
        ucmd, _ = dig.step(xdig, S_now[:, pl.meas_idx])
        ucmd = pl.limit(ucmd, u_prev, dig.Ts)
        U[-1] = (pending if model.computation_delay else ucmd)[0, 0]
    sig = {name: np.empty(len(t_grid)) for name in model.record}
    for i, t in enumerate(t_grid):
        held = np.array([[U[i]]]) if u is not None else None
        S, _, _, ucur = pl.evaluate(Z[i : i + 1, :n], Z[i : i + 1, n:], None, rk(t), held)
        for j, name in enumerate(model.record):
            sig[name][i] = ucur[0, 0] if j in pl.rec_cmd else S[0, pl.rec[j]]
    inp_h = human(t_grid)
    inp_l = (load(t_grid) if load is not None else np.zeros_like(t_grid)) + model.load
    settle = max(human.settle_time, load.settle_time if load is not None else 0.0)
    return SimResult(t_grid, sig, {model.human_input: inp_h, "f_ext": inp_l}, settle, dt, "adaptive", list(model.notes),
                     _period(human, load))


def _period(human, load):
    """The forcing's period when it is periodic (one periodic input, the other constant)."""
    if load is not None and load.settle_time > 0:
        return None
    return human.period
