"""Type aliases shared by the public signatures."""

from __future__ import annotations

import os
from typing import Union

#: A file path: str, bytes or os.PathLike (what `os.fsencode` takes).
StrPath = Union[str, bytes, "os.PathLike[str]", "os.PathLike[bytes]"]
