"""The web designer's server: one page, one WebSocket, the CLI's analyses behind both.

Protocol (JSON over ``/ws``).  The page sends ``{"id", "op", "params", "rate_hz", ...}``
where ``params`` maps config keys to numbers (applied to the given config as
``--set`` overrides, through the same validation as the CLI) and ``op`` is one of

``cheap``      verdicts, poles, small-gain sides, amplification, one simulated run
               (recomputed on every slider event; a newer ``cheap`` request
               supersedes one still queued, so the page only ever waits for the newest).
               The reply comes in parts, each sent as soon as it is computed
               (``{"part": "stability" | "small_gain" | "delay" | "simulation" |
               "sampled" | "final", "data": ...}``, see
               :func:`strongarm.serve.panels.cheap_parts`): the verdicts and the small-gain
               condition here, the delay study and the run in two other processes
               (:class:`~strongarm.serve.worker.Side`), both from the request on (the run
               is sent its reference root, the verdicts' rightmost root, once they have it,
               and waits for it only when the run is done); ``final`` (the whole ``analyze``
               object, cross-checked) always last.  It is ``analyze --json`` but for the
               intervals of ``[analysis] gain`` and the stable square of independent delays
               (``delay.unequal_delays`` None, its note says why): both come with the
               ``analysis`` op on release.  The last :data:`CACHED_REPLIES`
               complete replies are kept by the values (and rate) they are for, and sent
               again for the same values (back along a drag, undo);
``analysis``   the whole ``analyze --json`` object with the intervals of the config's
               ``[analysis] gain`` and the stable square of independent delays (on release, in
               the background);
``intervals``  the exact and small-gain interval of every slider key (on release);
``locus``      the root locus over one key (on release);
``map``        the two-delay map (on release): the crossing curves and the stable set
               first (a ``progress`` message with ``partial``), then the spectral grid;
``design``     ``strongarm design`` with the page's options, the values on screen as ``--set``
               (progress messages while it runs; ``cancel`` with slot ``design`` stops it);
``cancel``     stop a running heavy task (``slot``).

Heavy ops run in :class:`~strongarm.serve.worker.Background` child processes;
a newer request for the same op terminates the older one.  Every reply echoes
``id`` and ``op``; the page draws a reply only if its ``id`` is the newest it
sent for that op, so it never shows an answer for parameters no longer on
screen.  Errors come back as ``{"ok": false, "error": {"field", "message",
"text"}}`` with the text the CLI prints after ``strongarm: error:``.

Safety: the WebSocket's ``Origin`` must be this server's own address (a page
from elsewhere cannot drive it); every message is a pydantic model
(:class:`Request`) and every value goes through the config loader; the cost of
each request is bounded by :data:`strongarm.serve.panels.LIMITS`; the server
reads the given config and writes only the files the user saves (new ``.toml``
files below the folder it was started in; an existing file only after the
page confirms).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import math
import os
import queue
import threading
import warnings
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
from fastapi import FastAPI, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError

from ..config import load_config
from ..errors import ConfigError, StrongarmError
from ..report.jsonout import clean
from . import panels
from .worker import Background, Cancelled, TaskError, encode

__all__ = ["create_app", "Request", "SaveRequest", "CACHED_REPLIES"]

#: How many complete cheap replies the server keeps, by the values they are for.
CACHED_REPLIES = 64

class _Msg(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Request(_Msg):
    """One message from the page."""

    id: int = Field(ge=0, le=2**53 - 1)  # the page's request counter (a JavaScript safe integer)
    op: Literal["cheap", "analysis", "intervals", "locus", "map", "design", "cancel"]
    params: dict[str, object] = Field(default_factory=dict, max_length=2000)  # checked by _Design.sets
    rate_hz: float | None = None
    key: str | None = None  # locus: the parameter; intervals: the key to do first; cancel: the slot
    keys: list[str] | None = Field(default=None, max_length=500)  # intervals: these keys only (default: all)
    lo: float | None = None
    hi: float | None = None
    points: int | None = Field(default=None, ge=1)
    curve_points: int | None = Field(default=None, ge=1)  # map: points per crossing curve
    scale: Literal["log", "linear"] = "log"
    d1_max: float | None = None
    d2_max: float | None = None
    options: list[str] = Field(default_factory=list, max_length=64)  # design: strongarm design options


class SaveRequest(_Msg):
    """``POST /api/save``: write the page's design as a new config file."""

    params: dict[str, object] = Field(default_factory=dict, max_length=2000)
    path: str
    overwrite: StrictBool = False  # true only as JSON's true ("yes" once overwrote a file)


#: The ops whose tasks a ``cancel`` message may stop (its ``key``).
CANCELLABLE = ("analysis", "intervals", "locus", "map", "design")


def _own_hosts(server) -> set | None:
    """The ``host[:port]`` names of a server listening on ``server`` (host, port): its address
    and the loopback names; None when it listens beyond loopback (``--host``, warned), where the
    name a client uses cannot be known."""
    import ipaddress

    host, port = server[0], server[1]
    try:
        loop = host == "localhost" or ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        loop = False
    if not loop:
        return None
    names = {host if ":" not in host or host.startswith("[") else f"[{host}]", "127.0.0.1", "localhost", "[::1]"}
    return {f"{h}:{port}" for h in names} | (names if port == 80 else set())


def _page_hosts(server, host: str) -> set | None:
    """The ``host[:port]`` names this server's own page may have, for a request that names
    ``host`` as its Host; None when ``host`` is not this server (on loopback: a page of another
    site whose name was made to resolve to 127.0.0.1, DNS rebinding).  Beyond loopback the name a
    client uses cannot be known: the page's own origin is the host it was asked by."""
    own = _own_hosts(server)
    if own is None:
        return {host, host.removesuffix(":80"), f"{host}:80"}
    return own if host in own else None


def _settle(future: asyncio.Future, value) -> None:
    """``future``'s result, unless it has one already."""
    if not future.done():
        future.set_result(value)


def _error(e: Exception, cfg=None) -> dict:
    """The page's form of an error: its field (a model-level one, such as a reflex delay ``d1``,
    as the config key of ``cfg`` that sets it: :meth:`~strongarm.config.LoadedConfig.key_of`, as
    the CLI names it), message and the CLI's text."""
    if isinstance(e, (StrongarmError, TaskError)):
        key = cfg.key_of(e.field) if cfg is not None else e.field
        key = {"Ts": "--rate"}.get(key, key)  # the sampled analysis' sample time is the page's rate (1 / Ts)
        return {"field": key, "message": e.message, "text": str(e) if key == e.field else f"{key}: {e.message}"}
    if isinstance(e, ValidationError):
        err = e.errors()[0]
        loc = [str(p) for p in err["loc"]]
        if len(loc) > 1 and loc[0] == "params":  # a slider value: the config key is the field
            loc = loc[1:]
        field = ".".join(loc) or "message"
        return {"field": field, "message": err["msg"], "text": f"{field}: {err['msg']}"}
    if isinstance(e, (np.linalg.LinAlgError, OverflowError, FloatingPointError)):
        msg = f"numerical failure ({type(e).__name__}: {e}); are the parameters in a physical range?"
        return {"field": None, "message": msg, "text": msg}
    msg = f"internal error: {type(e).__name__}: {e}"
    return {"field": None, "message": msg, "text": msg}


#: Largest message the page sends (its values and options are a few kB).
MAX_MESSAGE_CHARS = 1_000_000


def _parse(got: dict):
    """A WebSocket message as JSON, or the :class:`ConfigError` that says why it is not one (a
    binary frame, text that is not JSON, numbers or nesting past what JSON readers take)."""
    text = got.get("text")
    if text is None:
        return ConfigError("must be a JSON text message, not binary", "message")
    if len(text) > MAX_MESSAGE_CHARS:
        return ConfigError(f"too long ({len(text)} characters, at most {MAX_MESSAGE_CHARS})", "message")
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as e:
        return ConfigError(f"not JSON ({type(e).__name__}: {str(e)[:120]})", "message")


class _Design:
    """The config the server was started with, and how page values become a config.  The file is
    read again when it changes on disk (its modification time or size): the values a page sends
    are then overrides of the file as it is now, and :attr:`stamp` tells replies apart."""

    def __init__(self, source: str, variant: str | None, root: Path):
        self.name = source
        self.variant = variant
        self.root = root.resolve()
        self._lock = threading.Lock()
        self.stamp = None
        self.source = load_config(source, (), variant).source
        self.refresh()

    def _stat(self):
        try:
            st = os.stat(self.source)
            return (st.st_mtime_ns, st.st_size)
        except OSError:
            return None

    def refresh(self) -> None:
        """Read the config again if its file changed since it was last read."""
        with self._lock:
            st = self._stat()
            if st == self.stamp and self.stamp is not None:
                return
            base = load_config(self.source, (), self.variant)
            self.base = base
            self.tunables = panels.tunables(base)
            self.keys = {t["key"] for t in self.tunables}
            self.base_values = {t["key"]: t["value"] for t in self.tunables}
            self.stamp = st

    def sets(self, params: dict) -> list:
        """The page's values as ``--set`` overrides of the config (those that differ from it),
        each checked as the CLI checks a ``--set`` value (the same messages)."""
        self.refresh()
        out = []
        for k, v in params.items():
            if k not in self.keys:
                raise ConfigError("not a tunable parameter of this config", k)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"must be a number (got {v!r})", k)
            try:
                x = float(v)
            except OverflowError:
                x = math.inf
            if not math.isfinite(x):
                raise ConfigError(f"must be a finite number (NaN and inf are not allowed) (got {v})", k)
            if self.base_values.get(k) != x:
                out.append((k, x))
        return out

    def config(self, params: dict):
        return load_config(self.source, self.sets(params), self.variant)

    def save_path(self, text: str) -> Path:
        if "\0" in text:
            raise ConfigError("a file name cannot hold a NUL character", "path")
        p = Path(text)
        if p.is_absolute() or ".." in p.parts or not p.parts:
            raise ConfigError("give a file name inside the folder the server was started in", "path")
        p = (self.root / p).resolve()
        if self.root not in p.parents:
            raise ConfigError("give a file name inside the folder the server was started in", "path")
        return p


def create_app(source: str = "kazerooni_part2", variant: str | None = None, root: str | Path = ".") -> FastAPI:
    """The designer's FastAPI application for one config (a TOML file or a built-in example)."""
    design = _Design(source, variant, Path(root))
    background = Background()
    # the last complete cheap replies, by the values they are for: the computations are
    # deterministic, so the same values get the same reply (newest last)
    replies: collections.OrderedDict = collections.OrderedDict()
    conn_no = [0]  # sockets accepted so far
    static = resources.files("strongarm.serve") / "static"
    @contextlib.asynccontextmanager
    async def lifespan(app):
        warm = asyncio.create_task(asyncio.to_thread(background.warm))  # while the page loads
        yield
        warm.cancel()
        background.close()  # no child outlives the server

    app = FastAPI(title="strongarm designer", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan)
    app.state.design = design
    app.state.background = background
    app.mount("/static", StaticFiles(directory=str(static)), name="static")

    @app.middleware("http")
    async def own_host_only(request, call_next):
        """On a loopback address, every HTTP request must name this server as its Host (a page
        of another site whose name was made to resolve to 127.0.0.1, DNS rebinding, cannot read
        or save), and a request that changes something must come from the server's own page
        (Origin, when the browser sends one)."""
        host = request.headers.get("host", "")
        own = _page_hosts(request.scope.get("server") or ("127.0.0.1", 80), host)
        if own is None:
            return JSONResponse(status_code=403, content={"ok": False, "error": {
                "field": "Host", "message": f"not this server ({host!r})", "text": f"Host: not this server ({host!r})"}})
        origin = request.headers.get("origin")
        if request.method not in ("GET", "HEAD") and origin is not None and origin.removeprefix("http://") not in own:
            return JSONResponse(status_code=403, content={"ok": False, "error": {
                "field": "Origin", "message": f"not this server's page ({origin!r})",
                "text": f"Origin: not this server's page ({origin!r})"}})
        return await call_next(request)

    @app.get("/")
    def index():
        return FileResponse(str(static / "index.html"), media_type="text/html")

    @app.get("/api/init")
    def init():
        design.refresh()
        cfg = design.base
        sm = cfg.model.simulation
        return clean({
            "source": design.name,
            "path": design.source,
            "title": cfg.model.title,
            "units": getattr(cfg.model, "units", "") or "",
            "variant": design.variant,
            "model": cfg.model.model,
            "tunables": design.tunables,
            "gain": cfg.model.analysis.gain if cfg.model.analysis else None,
            "rate_hz": (1.0 / sm.Ts) if (sm is not None and sm.Ts) else None,
            "limits": panels.LIMITS,
        })

    @app.post("/api/save")
    def save(req: dict):
        from ..configfile import write

        try:
            body = SaveRequest.model_validate(req)
            cfg = design.config(body.params)
            path = design.save_path(body.path)
            if path.exists() and not body.overwrite:
                return JSONResponse(status_code=409, content={"ok": False, "exists": True, "error": {
                    "field": "path", "message": f"{body.path} exists", "text": f"path: {body.path} exists"}})
            header = (f"Saved by the strongarm designer from {design.name}"
                      + (f" (variant {design.variant})" if design.variant else "") + ".\n"
                      + "Equivalent: " + panels.cli_line(design.name, body.params, design.base_values,
                                                         variant=design.variant))
            raw = {k: v for k, v in cfg.raw.items()}
            write(raw, path, force=body.overwrite, header=header, field="path")
        except (StrongarmError, ValidationError) as e:
            return JSONResponse(status_code=422, content={"ok": False, "error": _error(e)})
        except OSError as e:  # a name the file system refuses (too long, ...): it was answered 500
            return JSONResponse(status_code=422, content={"ok": False, "error": _error(
                ConfigError(f"cannot be written ({e.strerror or e})", "path"))})
        return {"ok": True, "path": str(path.relative_to(design.root))}

    @app.get("/api/exists")
    def exists(path: str):
        try:
            return {"ok": True, "exists": design.save_path(path).exists()}
        except StrongarmError as e:
            return JSONResponse(status_code=422, content={"ok": False, "error": _error(e)})
        except OSError as e:
            return JSONResponse(status_code=422, content={"ok": False, "error": _error(
                ConfigError(f"not a name a file can have here ({e.strerror or e})", "path"))})

    @app.get("/api/cli")
    def cli(params: str = "", rate_hz: float | None = None):
        try:
            try:
                p = json.loads(params) if params else {}
            except (ValueError, RecursionError):  # not JSON, an integer past Python's digit limit, deep nesting
                raise ConfigError("must be a JSON object of config keys and numbers", "params") from None
            if not isinstance(p, dict):
                raise ConfigError("must be a JSON object", "params")
            design.sets(p)
            line = panels.cli_line(design.name, p, design.base_values, rate_hz, design.variant)
        except (StrongarmError, ValueError) as e:
            return JSONResponse(status_code=422, content={"ok": False, "error": _error(e)})
        return {"ok": True, "line": line}

    def _allowed(ws: WebSocket) -> bool:
        """The socket's Host is this server and its Origin this server's page (as for HTTP: on
        port 80 a browser's origin has no port; beyond loopback the page's origin is its Host)."""
        origin = ws.headers.get("origin")
        if origin is None or not origin.startswith("http://"):
            return False
        own = _page_hosts(ws.scope.get("server") or ("127.0.0.1", 80), ws.headers.get("host", ""))
        return own is not None and origin.removeprefix("http://") in own

    def _parts(req: Request, sets: list, delay, on_stability):
        """The cheap parts of ``req`` computed here (a generator: one ``next`` per part, run in a
        thread); the delay study and the simulation come from the side processes (``delay()``).
        ``sets``: the request's overrides (:meth:`_Design.sets`, checked once per request).
        ``on_stability(result)``: called (in that thread) with the stability result once it exists
        (the run's reference root)."""
        cfg = load_config(design.source, sets, design.variant)
        gen = panels.cheap_parts(cfg, req.rate_hz, with_sim=False, delay=delay, unequal=False,
                                 on_stability=on_stability)

        def step():  # (part, its data as JSON text), or None after the last
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
                got = next(gen, None)
                if got is not None and got[0] == "delay":  # the side process has sent it
                    got = next(gen, None)
                return None if got is None else (got[0], encode(got[1]))
        return step

    def _heavy_args(req: Request) -> tuple[str, dict]:
        if req.op == "intervals":  # the moved key first, then the others
            wanted = [t["key"] for t in design.tunables] if req.keys is None else list(dict.fromkeys(req.keys))
            for k in wanted:
                if k not in design.keys:
                    raise ConfigError("not a tunable parameter of this config", k)
            first = [k for k in (req.key,) if k in wanted]
            return "intervals", {"keys": first + [k for k in wanted if k not in first]}
        if req.op == "locus":
            if req.key is None or req.lo is None or req.hi is None:
                raise ConfigError("needs key, lo and hi", "locus")
            return "locus", {"key": req.key, "lo": req.lo, "hi": req.hi, "n": req.points or 200, "scale": req.scale}
        if req.op == "design":
            return "design", {"options": list(req.options)}
        if req.op == "analysis":
            return "analysis", {"rate_hz": req.rate_hz}
        return "delay_map", {"d1_max": req.d1_max, "d2_max": req.d2_max, "n": req.points or 40,
                             "curve_points": req.curve_points or 200}

    @app.websocket("/ws")
    async def ws_endpoint(ws: WebSocket):
        if not _allowed(ws):
            await ws.close(code=1008)
            return
        await ws.accept()
        conn_no[0] += 1
        mine = f"ws{conn_no[0]}:"  # this socket's heavy slots: another page's tasks are not its to stop
        pending: dict = {"cheap": None}
        sent: dict[int, list] = {}  # request id -> the parts sent so far
        failed: set = set()  # requests answered by an error, whose side parts are still running
        wake = asyncio.Event()
        send_lock = asyncio.Lock()
        tasks: dict[str, asyncio.Task] = {}

        async def send(msg):
            await send_text(encode(msg))

        async def send_text(text: str):
            async with send_lock:
                try:
                    await ws.send_text(text)
                except (WebSocketDisconnect, RuntimeError):  # the page has gone: nobody to tell
                    pass

        async def cheap_loop():
            while True:
                await wake.wait()
                wake.clear()
                req = pending["cheap"]
                pending["cheap"] = None
                if req is None:
                    continue
                delay_task = sim_task = stability = None
                try:  # each part goes to the page as soon as it is computed, here or in the side process
                    # the config file as it is now (read again if it changed), then the values
                    sets = design.sets(req.params)  # checked once: every part is for these overrides
                    panels.check_rate(req.rate_hz)  # the whole request checked before any part starts
                    key = (tuple(sorted(sets)), design.stamp, req.rate_hz)
                    if key in replies:  # the same values again (back along a drag, undo): the same reply
                        replies.move_to_end(key)
                        for part, text in replies[key]:
                            await send_part(req.id, part, text)
                        continue
                    sent[req.id] = []
                    box: queue.Queue = queue.Queue()

                    def delay():
                        got = box.get()
                        if isinstance(got, Exception):
                            raise got
                        return got

                    # the delay study and the run need nothing from here: they start with the request;
                    # the run's reference root follows when the verdicts (the first part) have it
                    loop = asyncio.get_running_loop()
                    stability = loop.create_future()
                    delay_task = asyncio.create_task(side_delay(req, sets, box))
                    sim_task = asyncio.create_task(side_sim(req, sets, stability))
                    step = await asyncio.to_thread(_parts, req, sets, delay,
                                                   lambda r: loop.call_soon_threadsafe(_settle, stability, r))
                    while (got := await asyncio.to_thread(step)) is not None:  # the delay part: from the side
                        part, text = got
                        if part == "final":
                            await delay_task  # the reply is complete when the last part is
                            await sim_task
                        await emit(req, part, text)
                        if part == "final":
                            replies[key] = sent.pop(req.id)
                            while len(replies) > CACHED_REPLIES:
                                replies.popitem(last=False)
                except Exception as e:  # noqa: BLE001 - every error goes to the page
                    failed.add(req.id)  # the last message of this request: no part of it follows
                    await send({"id": req.id, "op": "cheap", "ok": False, "error": _error(e, design.base)})
                finally:
                    sent.pop(req.id, None)
                    if stability is not None:  # an error before the verdicts: the run computes its own
                        _settle(stability, None)  # root, and never waits for ever
                    for t in (delay_task, sim_task):
                        if t is not None:
                            with contextlib.suppress(Exception):
                                await t
                    failed.discard(req.id)

        async def send_part(rid: int, part: str, text: str):
            """A part of a cheap reply, its data already JSON text (ids are ints, parts plain names)."""
            await send_text(f'{{"id":{int(rid)},"op":"cheap","ok":true,"part":{json.dumps(part)},"data":{text}}}')

        async def emit(req: Request, part: str, text: str):
            if req.id in failed:
                return
            if req.id in sent:
                sent[req.id].append((part, text))
            await send_part(req.id, part, text)

        async def side_delay(req: Request, sets: list, box: queue.Queue):
            """The delay study, in its side process, to the page and to ``box`` (where the main part
            waits for it)."""
            handed = False

            async def on_part(part, text):
                nonlocal handed
                d = json.loads(text)["analysis"]["delay"]
                box.put(d)
                handed = True
                if d is not None:
                    await emit(req, part, text)

            try:
                await background.side.run("side_parts", design.source, design.variant, sets,
                                          {"parts": ["delay"], "unequal": False}, on_part)
            except Exception as e:  # noqa: BLE001 - to the main part, which reports it
                if not handed:
                    box.put(e)
                    handed = True
                raise
            finally:
                if not handed:
                    box.put(TaskError(None, "internal error: the side process gave no delay study"))

        async def side_sim(req: Request, sets: list, stability):
            """The run, in its side process, to the page, from the request on.  ``stability``: a
            future of the config's stability result, computed here for the verdicts; the run's
            process waits for it only once the run is done, for its reference root (computing it
            again would cost 2-3 ms of its 11-13)."""
            await background.sim.run("side_parts", design.source, design.variant, sets, {"parts": ["simulation"]},
                                     lambda part, text: emit(req, part, text), later={"stability": stability})

        async def heavy(req: Request):
            async def progress(done, total, partial):
                await send({"id": req.id, "op": req.op, "ok": True, "progress": [done, total], "partial": partial})

            try:
                fn, kwargs = _heavy_args(req)
                sets = design.sets(req.params)
                data = await background.run(mine + req.op, fn, design.source, design.variant, sets, kwargs,
                                            on_progress=progress if req.op in ("intervals", "design", "map") else None)
                await send({"id": req.id, "op": req.op, "ok": True, "data": data})
            except Cancelled:
                await send({"id": req.id, "op": req.op, "ok": False, "cancelled": True})
            except Exception as e:  # noqa: BLE001
                await send({"id": req.id, "op": req.op, "ok": False, "error": _error(e, design.base)})

        loop_task = asyncio.create_task(cheap_loop())
        try:
            while True:
                got = await ws.receive()
                if got.get("type") == "websocket.disconnect":
                    break
                raw = _parse(got)
                try:
                    if isinstance(raw, ConfigError):
                        raise raw
                    req = Request.model_validate(raw)
                except (ValidationError, ConfigError) as e:
                    # the id and op echoed only when they are what the page sends (a number, a name)
                    rid, op = (raw.get("id"), raw.get("op")) if isinstance(raw, dict) else (None, None)
                    await send({"id": rid if isinstance(rid, int) and 0 <= rid < 2**53 else None,
                                "op": op if isinstance(op, str) and len(op) <= 32 else None,
                                "ok": False, "error": _error(e)})
                    continue
                if req.op == "cheap":
                    pending["cheap"] = req  # supersedes a queued one
                    wake.set()
                elif req.op == "cancel":  # answered: whether a task of that slot was running
                    slot = req.key or ""
                    if slot not in CANCELLABLE:
                        await send({"id": req.id, "op": "cancel", "ok": False, "error": _error(ConfigError(
                            f"not a task that can be cancelled (one of {', '.join(CANCELLABLE)})", "key"))})
                        continue
                    running = slot in tasks and not tasks[slot].done()
                    if running:
                        background.cancel(mine + slot)
                    await send({"id": req.id, "op": "cancel", "ok": True, "key": slot, "cancelled": running})
                else:
                    old = tasks.get(req.op)
                    if old is not None and not old.done():
                        background.cancel(mine + req.op)
                    tasks[req.op] = asyncio.create_task(heavy(req))
        except WebSocketDisconnect:
            pass
        finally:
            loop_task.cancel()
            for slot in list(tasks):
                background.cancel(mine + slot)

    return app
