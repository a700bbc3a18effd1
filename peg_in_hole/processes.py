"""The one rule for starting worker processes: the script that starts them guards its work.

Training's subprocess envs (``SubprocVecEnv``, the forkserver start method) and the deployment's
two processes (spawn) each import the parent's ``__main__`` script again in every worker, as
``__mp_main__``. A script that trains at module level, with no ``if __name__ == "__main__":``
block, so starts its training over in each worker, which starts workers of its own. This
refuses such a script in one line, before any worker starts.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path


def _guarded(tree: ast.Module) -> bool:
    """Whether the module has a top-level ``if __name__ == "__main__":`` block."""
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Compare):
            sides = [node.test.left, *node.test.comparators]
            names = {s.id for s in sides if isinstance(s, ast.Name)}
            values = {s.value for s in sides if isinstance(s, ast.Constant)}
            if names == {"__name__"} and values == {"__main__"}:
                return True
    return False


def unguarded_main() -> Path | None:
    """The ``__main__`` script of this process where it has no ``__main__`` guard; None where
    it has one, or where ``__main__`` is not a file a worker would import again (an
    interactive session, ``python -c``, or a file that cannot be read)."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    path = getattr(main, "__file__", None)
    if path is None or (spec is not None and spec.name.endswith(".__main__")):
        return None  # `python -m package`: multiprocessing does not import its __main__ again
    try:
        tree = ast.parse(Path(path).read_text())
    except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
        return None
    return None if _guarded(tree) else Path(path)


def require_main_guard(what: str) -> None:
    """Refuse to start ``what`` (worker processes) from a script with no ``__main__`` guard."""
    path = unguarded_main()
    if path is not None:
        raise RuntimeError(
            f"{what} import {path.name} again in each worker: put its work under "
            f'`if __name__ == "__main__":` (or run one env in this process: --n-envs 1)'
        )


__all__ = ["require_main_guard", "unguarded_main"]
