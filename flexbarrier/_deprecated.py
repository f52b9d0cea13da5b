"""Old module paths kept as shims (issue 11 moved the physics into ``flexbarrier.physics``).

Importing an old path warns with a DeprecationWarning and installs a stand-in that hands every
attribute (public or not) on to the new module. Python then binds the stand-in as an attribute
of the package, where one old path (``flexbarrier.runup``) has the name of a public function
(:func:`flexbarrier.runup`): so the stand-in is also callable as that function, and
``flexbarrier.runup(...)`` keeps working after ``import flexbarrier.runup``.
"""

import importlib
import sys
import types
import warnings

#: old module -> new module
MOVED = {f"flexbarrier.{m}": f"flexbarrier.physics.{m}"
         for m in ("existing", "pileup", "runup", "mechanisms", "hydrograph", "timemarch", "interaction")}
MOVED["flexbarrier.assess"] = "flexbarrier.assessment"   # issue 12: the module had the function's name


class _Moved(types.ModuleType):
    def __init__(self, old, new, function=None):
        super().__init__(old, new.__doc__)
        self.__dict__.update(_new=new, _function=function, __file__=getattr(new, "__file__", None))

    def __getattr__(self, name):
        return getattr(self.__dict__["_new"], name)

    def __call__(self, *args, **kwargs):
        function = self.__dict__["_function"]
        if function is None:
            raise TypeError(f"module {self.__name__!r} is not callable")
        return function(*args, **kwargs)


def redirect(old: str) -> None:
    new = MOVED[old]
    warnings.warn(f"{old} moved to {new}; import it from there (or the name from flexbarrier)",
                  DeprecationWarning, stacklevel=3)
    module = importlib.import_module(new)
    package = sys.modules["flexbarrier"]
    # the package's names load on first use: ask it (its __getattr__), not its __dict__
    same_name = getattr(package, old.rpartition(".")[2], None)
    sys.modules[old] = _Moved(old, module, same_name if callable(same_name) else None)
