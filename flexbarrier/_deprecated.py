"""Old module paths kept as shims (issue 11 moved the physics into ``flexbarrier.physics``).

Importing an old path warns once with a DeprecationWarning and hands back the new module
itself, so every name (public or not) is where it was.
"""

import importlib
import sys
import warnings

#: old module -> new module
MOVED = {f"flexbarrier.{m}": f"flexbarrier.physics.{m}"
         for m in ("existing", "pileup", "runup", "mechanisms", "hydrograph", "timemarch", "interaction")}


def redirect(old: str) -> None:
    new = MOVED[old]
    warnings.warn(f"{old} moved to {new}; import it from there (or the name from flexbarrier)",
                  DeprecationWarning, stacklevel=3)
    sys.modules[old] = importlib.import_module(new)
