"""The independent checker (never imports the learner, torch or gymnasium).

``abfcert.check`` is both this package and the public function ``abfcert.check(candidate, …)``
(:func:`abfcert.api.check`): importing a submodule binds the package to the attribute, so the
package itself is made callable and forwards to the API.
"""

from __future__ import annotations

import sys
import types
from typing import Any


class _CallablePackage(types.ModuleType):
    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from abfcert.api import check

        return check(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
