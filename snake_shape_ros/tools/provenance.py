"""Where and how an artifact was measured: the ``provenance`` block every result JSON carries.

Usage (in a tool that writes a result)::

    from snake_shape_ros.tools import provenance

    data['provenance'] = provenance.collect(__spec__.name, args)

:func:`collect` returns a JSON-ready dict:

``command``
    The command line that made the artifact (``python -m <module> <args>``).
``commit``, ``dirty``
    ``git rev-parse HEAD`` of the checkout the package runs from, and whether its tracked files
    differed from it (``None`` for both outside a git checkout).  Documentation and results
    (``doc/``, Markdown files) do not count: a run that rewrites an artifact stays clean.
``date``
    UTC time of the call, ISO 8601 to the second.
``machine``
    ``hostname``, ``cpu_model`` (``/proc/cpuinfo``), ``cores`` (logical CPUs) and
    ``memory_bytes`` (``/proc/meminfo`` MemTotal).
``load_average_start``, ``load_average``
    1, 5 and 15 min load averages when this module was first imported (the tools import it at
    start-up, so: when the measurement started) and at the call.
``python``
    The interpreter's version.
``recorded``
    ``True``: the tool recorded this block itself.  Artifacts written before the tools did carry
    a block made from git history instead (:func:`from_history`), with ``recorded`` ``False``.
"""

from __future__ import annotations

import datetime
import os
import platform
import shlex
import socket
import subprocess
import sys
from pathlib import Path

# The checkout this package runs from (an editable install: the repository).
REPOSITORY = Path(__file__).resolve().parents[2]

# What ``dirty`` looks at: everything tracked but the documentation and the results.
CODE_PATHS = ('.', ':(exclude)doc', ':(exclude)*.md')

# When the tool started: the tools import this module at start-up.
LOAD_AVERAGE_START = list(os.getloadavg())


def _git(*args: str, cwd: Path = REPOSITORY) -> str | None:
    """Output of ``git args`` in ``cwd`` (stripped), ``None`` when git or the checkout is missing."""
    try:
        done = subprocess.run(
            ('git', *args), cwd=cwd, capture_output=True, text=True, timeout=20, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def _proc_field(path: str, name: str) -> str | None:
    """Return the value of the first ``name : value`` line of a /proc file, ``None`` when absent."""
    try:
        with open(path, encoding='utf-8') as stream:
            for line in stream:
                key, _, value = line.partition(':')
                if key.strip() == name:
                    return value.strip()
    except OSError:
        return None
    return None


def machine() -> dict:
    """Hostname, CPU model, logical cores and memory [bytes] of this machine."""
    memory = _proc_field('/proc/meminfo', 'MemTotal')  # "6093212 kB"
    return {
        'hostname': socket.gethostname(),
        'cpu_model': _proc_field('/proc/cpuinfo', 'model name') or platform.processor() or None,
        'cores': os.cpu_count(),
        'memory_bytes': int(memory.split()[0]) * 1024 if memory else None,
    }


def command_line(module: str, args=None) -> str:
    """``python -m module args``; ``args`` ``None`` means this process's own arguments."""
    args = sys.argv[1:] if args is None else list(args)
    return ' '.join(['python', '-m', module, *(shlex.quote(str(a)) for a in args)])


def collect(module: str, args=None, repository: Path = REPOSITORY) -> dict:
    """Return the provenance block of an artifact made now by ``python -m module args``."""
    commit = _git('rev-parse', 'HEAD', cwd=repository)
    status = (
        _git('status', '--porcelain', '--untracked-files=no', '--', *CODE_PATHS, cwd=repository)
        if commit
        else None
    )
    return {
        'command': command_line(module, args),
        'commit': commit,
        'dirty': None if status is None else bool(status),
        'date': datetime.datetime.now(datetime.UTC).replace(microsecond=0).isoformat(),
        'machine': machine(),
        'load_average_start': LOAD_AVERAGE_START,
        'load_average': list(os.getloadavg()),
        'python': platform.python_version(),
        'recorded': True,
    }


def from_history(path: Path, command: str | None = None) -> dict:
    """Return a provenance block for an artifact written before its tool recorded one.

    ``commit`` is the commit that added the file's current content (``git log -1`` of the file,
    which is ``--diff-filter=A`` for a file never changed since), ``date`` that commit's date;
    the machine was not recorded.  ``command`` is the one documented for the file, if known.
    """
    path = Path(path).resolve()
    found = _git('log', '-1', '--format=%H %cI', '--', path.name, cwd=path.parent)
    commit, _, date = (found or '').partition(' ')
    return {
        'command': command,
        'commit': commit or None,
        'dirty': None,
        'date': date or None,
        'machine': None,
        'recorded': False,
    }
