"""The one place the project's MAVLink 2 dialect is imported (pymavlink's generated code, used
as a pure codec).

The dialect is MAVLink's common.xml plus gcs-swarm's lockstep handshake (``gcs_swarm.xml``
beside this file: SIM_LOCKSTEP_GRANT / SIM_LOCKSTEP_STATUS). pymavlink's own mavgen turns it
into Python on first use, into a cache keyed by the XML and pymavlink's version (as numba
caches its kernels), so an install ships no generated code and a pymavlink upgrade regenerates
it. Every message of common.xml keeps its id, CRC extra and class: a peer speaking plain
common.xml (PX4, MAVSDK, QGroundControl) sees no difference.

``MAVLINK20`` must be set before pymavlink's ``mavutil`` is imported anywhere in the process
(it selects the wire version there); the generated module itself is always MAVLink 2.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import io
import os
import py_compile
import shutil
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

os.environ.setdefault("MAVLINK20", "1")

import pymavlink  # its package only: the dialect modules load on use

DIALECT_XML = Path(__file__).with_name("gcs_swarm.xml")
_MODULE_NAME = "gcs_swarm.mavlink._generated_v20"
#: the XML files common.xml includes, copied beside ours for mavgen
_INCLUDES = ("common.xml", "standard.xml", "minimal.xml")


def _cache_dir() -> Path:
    """Where generated dialects live: $GCS_SWARM_CACHE_DIR, else $XDG_CACHE_HOME/gcs-swarm,
    else ~/.cache/gcs-swarm."""
    env = os.environ.get("GCS_SWARM_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "gcs-swarm"


def _generate(target: Path) -> None:
    """Run mavgen on our XML, byte-compiled into ``target`` (.pyc; the source beside it as
    .py, for reading), written atomically: concurrent first uses (the coordinator and the
    simulator start together) each write whole files and the last rename wins."""
    from pymavlink.generator import mavgen

    src = _pymavlink_xml_dir()
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        work = Path(tmp)
        for name in _INCLUDES:
            shutil.copy(src / name, work / name)
        xml = work / DIALECT_XML.name
        shutil.copy(DIALECT_XML, xml)
        out = work / "dialect.py"
        opts = mavgen.Opts(str(out), wire_protocol=mavgen.mavparse.PROTOCOL_2_0,
                           language="Python3", validate=False)
        chatter = io.StringIO()  # mavgen prints its progress; sim-bridge's stdout is parsed
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            ok = mavgen.mavgen(opts, [str(xml)])
        if not ok:
            raise RuntimeError(f"mavgen failed on {DIALECT_XML}: {chatter.getvalue()[-500:]}")
        # byte-compiled here, whatever PYTHONDONTWRITEBYTECODE says: compiling 1.8 MB of
        # source costs 0.3 s at every start, loading the bytecode 0.03 s
        py_compile.compile(str(out), cfile=str(work / "dialect.pyc"), doraise=True)
        os.replace(out, target.with_suffix(".py"))
        os.replace(work / "dialect.pyc", target)


def _pymavlink_xml_dir() -> Path:
    """pymavlink's v2.0 message definitions (found without importing its common dialect)."""
    spec = importlib.util.find_spec("pymavlink.dialects.v20")
    assert spec is not None and spec.submodule_search_locations
    return Path(next(iter(spec.submodule_search_locations)))


def _load() -> ModuleType:
    key = hashlib.sha256(DIALECT_XML.read_bytes()
                         + pymavlink.__version__.encode()
                         + (_pymavlink_xml_dir() / "common.xml").read_bytes())
    # bytecode is per interpreter version: its cache tag is part of the name
    name = f"gcs_swarm_v20_{key.hexdigest()[:16]}.{sys.implementation.cache_tag}.pyc"
    target = _cache_dir() / "dialect" / name
    if not target.exists():
        try:
            _generate(target)
        except OSError:  # an unwritable cache: the temporary directory instead
            target = Path(tempfile.gettempdir()) / "gcs-swarm-dialect" / name
            if not target.exists():
                _generate(target)
    loader = importlib.machinery.SourcelessFileLoader(_MODULE_NAME, str(target))
    spec = importlib.util.spec_from_loader(_MODULE_NAME, loader)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[_MODULE_NAME] = module
    spec.loader.exec_module(module)
    return module


if TYPE_CHECKING:  # the type checker reads pymavlink's common.xml module: same classes
    from pymavlink.dialects.v20 import common as mavlink2
else:
    mavlink2 = _load()

MAVLinkMessage = mavlink2.MAVLink_message
MAVError = mavlink2.MAVError

#: True when pymavlink found ``fastcrc`` (2-3x faster CRC than its pure-Python fallback).
FAST_CRC = mavlink2.mcrf4xx is not None

__all__ = ["FAST_CRC", "MAVError", "MAVLinkMessage", "mavlink2"]
