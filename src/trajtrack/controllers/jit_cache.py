"""A caching C compiler command for CasADi's just-in-time compilation (standard library
only: it runs as a script, ``python jit_cache.py CACHE COMPILER ARGS…``, once per object).

A call that compiles one C file (``-c SRC … -o OBJ``) is answered from ``CACHE/jit-<hash>.o``
when present, the hash taken over the compiler, its other arguments and the source with its
file name's stem (CasADi's random suffix) masked; otherwise it compiles and stores the
object there, written whole (a temporary, then os.replace). Any other call (the link) runs
the compiler as given. Exit status: the compiler's.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile


def cached_compile(cache: str, compiler: str, args: list[str]) -> int:
    """Run ``compiler args`` through the cache folder ``cache``; the exit status."""
    sources = [a for a in args if a.endswith(".c")]
    if "-c" not in args or "-o" not in args or len(sources) != 1:
        return subprocess.call([compiler, *args])
    source, out = sources[0], args[args.index("-o") + 1]
    stem = os.path.splitext(os.path.basename(source))[0].encode()
    with open(source, "rb") as f:
        text = f.read().replace(stem, b"@")
    rest = [a.encode() for a in args if a not in (source, out)]
    key = hashlib.sha256(b"\0".join([compiler.encode(), *rest, text])).hexdigest()[:24]
    cached = os.path.join(cache, f"jit-{key}.o")
    if os.path.isfile(cached):
        shutil.copyfile(cached, out)
        return 0
    status = subprocess.call([compiler, *args])
    if status == 0:
        os.makedirs(cache, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=cache, prefix=f".jit-{key}.", suffix=".tmp.o")
        os.close(fd)
        try:
            shutil.copyfile(out, tmp)
            os.replace(tmp, cached)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return status


if __name__ == "__main__":
    sys.exit(cached_compile(sys.argv[1], sys.argv[2], sys.argv[3:]))
