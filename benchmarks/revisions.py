"""Earlier revisions of this repository, checked out side by side for A/B benchmarks.

Used by ``env_ab.py``, ``loop.py`` and ``sensors.py``: each REV goes into a temporary detached git
worktree, removed again when the block ends (also on an error).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path


class UnknownRevision(ValueError):
    """A REV that git cannot resolve to a commit."""


def git(root: Path, *args: str) -> str:
    """``git -C root args...``'s stdout; RuntimeError with git's last line on failure."""
    out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr else "git failed")
    return out.stdout.strip()


def repo_root(here: Path) -> Path:
    """The top of the git checkout that holds ``here``."""
    return Path(git(here, "rev-parse", "--show-toplevel"))


@contextmanager
def checkouts(root: Path, revs: Sequence[str]) -> Iterator[list[tuple[str, Path]]]:
    """``[(short sha, worktree)]`` for each of ``revs``, removed when the block ends.

    Raises:
        UnknownRevision: naming the first REV git cannot resolve (nothing is left behind).
    """
    made: list[tuple[str, Path]] = []
    try:
        for rev in revs:
            try:
                sha = git(root, "rev-parse", "--verify", "--short", f"{rev}^{{commit}}")
            except RuntimeError:
                raise UnknownRevision(rev) from None
            tree = Path(tempfile.mkdtemp(prefix=f"conesim-{sha}-"))
            git(root, "worktree", "add", "--detach", str(tree), sha)
            made.append((sha, tree))
        yield made
    finally:
        for _, tree in made:
            git(root, "worktree", "remove", "--force", str(tree))


def in_turn(codes: Sequence, r: int) -> list:
    """The codes in round ``r``'s order: as given in even rounds, reversed in odd ones
    (a code that always ran first or last would carry whatever that place costs)."""
    return list(codes) if r % 2 == 0 else list(codes)[::-1]


def run_python(root: Path, code: str) -> str:
    """Runs ``code`` in a fresh interpreter with ``root``'s code first on the path
    (``PYTHONPATH`` = ``root``, cwd ``root``) and returns its last line of output.

    Raises:
        RuntimeError: the child failed (its last line of stderr, prefixed by ``root``).
    """
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=root
    )
    if out.returncode != 0:
        err = out.stderr.strip().splitlines()
        raise RuntimeError(f"{root}: {err[-1] if err else f'exit {out.returncode}'}")
    lines = out.stdout.strip().splitlines()
    return lines[-1] if lines else ""
